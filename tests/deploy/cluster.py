"""The rendered objects of one kustomization run as pods: a cluster without a cluster.

Each Deployment becomes one pod (tests/deploy/kubelet.py) in its own network namespace with its
own address on a private bridge (tests/deploy/netns.py). Service names (short and FQDN) resolve
to the selected pods' addresses through /etc/netns/<ns>/hosts, which `ip netns exec`
bind-mounts over /etc/hosts. The onboard side gets two more namespaces: the link emulator's, on
the pod network, and the drone's, which reaches only the link's.
"""
import binascii
import os
import sys
import tempfile
import threading

import manifests as m
from kubelet import Pod, probe_budget, tail
from netns import DRONE_IP, LINK_DRONE_IP, LINK_EDGE_IP, POD_NET, HarnessError, Netns, exec_prefix

from paced5g_sim.mission import procs

HERE = os.path.dirname(os.path.abspath(__file__))
IMAGE_INSTALL = "/opt/paced5g/install"
IMAGE_SOLVER_CACHE = "/opt/paced5g/solver-cache"
CLUSTER_DOMAIN = "svc.cluster.local"


class Harness:
    """The rendered objects of one kustomization, run as pods. Use as a context manager."""

    _runs = 0  # harnesses of this process so far: each names its namespaces p5dep<pid>n<run>-*
    pod_class = Pod  # images.ImageHarness: pods that run from the built images

    def __init__(self, objs, workdir=None, devel=None, secrets=None):
        self.objs = objs
        self.prefix = None
        self.devel = devel or find_devel()
        self.workdir = workdir or tempfile.mkdtemp(prefix="p5dep-harness-")
        self.configmaps = {c["metadata"]["name"]: c.get("data", {}) for c in m.of_kind(objs, "ConfigMap")}
        self.secrets = dict(secrets or {})
        self.image_env = self._image_env()
        # Made by the image build (not COPY'd from the checkout): the checkout's counterparts.
        self.built_paths = {IMAGE_INSTALL: self.devel, IMAGE_SOLVER_CACHE: self.image_env["PACED5G_SOLVER_CACHE"]}
        os.makedirs(self.built_paths[IMAGE_SOLVER_CACHE], exist_ok=True)
        self._procs = []
        self._lock = threading.Lock()
        self.net = None
        self.pods = {}
        self.extra = {}

    def _image_env(self):
        """The image's ENV, as this checkout provides it (PATH with the venv, devel instead of install)."""
        env = {"PATH": os.environ["PATH"], "HOME": self.workdir, "LANG": os.environ.get("LANG", "C.UTF-8"),
               "PACED5G_OVERLAY": self.devel, "PYTHONUNBUFFERED": "1",
               "PACED5G_SOLVER_CACHE": os.path.join(m.ROOT, ".paced5g", "solver_cache")}
        if os.environ.get("VIRTUAL_ENV"):
            env["VIRTUAL_ENV"] = os.environ["VIRTUAL_ENV"]
        return env

    def track(self, proc):
        with self._lock:
            self._procs.append(proc)

    def __enter__(self):
        Netns.remove_stale()
        Harness._runs += 1
        self.prefix = "p5dep%dn%d" % (os.getpid(), Harness._runs)
        self.net = Netns(self.prefix)
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        for p in reversed(self._procs):
            procs.stop(p)
        self._procs = []
        if self.net is not None:
            self.net.remove()
            self.net = None

    # -- bring-up
    def create_pods(self, only=None):
        deploys = sorted(m.of_kind(self.objs, "Deployment"), key=lambda d: (d["metadata"]["name"] != "ros-master",
                                                                            d["metadata"]["name"]))
        for i, d in enumerate(deploys):
            if only is not None and d["metadata"]["name"] not in only:
                continue
            pod = self.pod_class(self, d, "%s.%d" % (POD_NET, 10 + i))
            pod.ns = self.net.host(pod.name, pod.ip)
            self.pods[pod.name] = pod
        hosts = self.service_hosts()
        for pod in self.pods.values():
            self.net.write_etc(pod.ns, hosts + [(pod.ip, [pod.name])])
        return self.pods

    def service_hosts(self):
        """[(ip, names)] for every Service with a selector: what cluster DNS would answer."""
        res = []
        for svc in m.of_kind(self.objs, "Service"):
            name, ns = svc["metadata"]["name"], svc["metadata"]["namespace"]
            names = [name, "%s.%s" % (name, ns), "%s.%s.svc" % (name, ns), "%s.%s.%s" % (name, ns, CLUSTER_DOMAIN)]
            for d in m.pods_selected(self.objs, svc["spec"].get("selector", {})):
                if d["metadata"]["name"] in self.pods:
                    res.append((self.pods[d["metadata"]["name"]].ip, names))
        return res

    def each_pod_at_once(self, fn):
        """``fn(pod)`` for every pod in its own thread, as a cluster acts on pods; every pod's
        HarnessError is collected and raised together once all are done."""
        errors = []

        def run(pod):
            try:
                fn(pod)
            except HarnessError as e:
                errors.append(str(e))

        threads = [threading.Thread(target=run, args=(p,)) for p in self.pods.values()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if errors:
            raise HarnessError("; ".join(errors))

    def start_pods(self, init_timeout=60.0):
        """All pods at once, as a cluster does: each runs its init containers, then its container."""
        def bring_up(pod):
            pod.run_init(init_timeout)
            pod.start()

        self.each_pod_at_once(bring_up)

    def wait_probe(self, pod, kind, want_ok=True, timeout=60.0):
        """Until the probe passes (or, want_ok False, fails); HarnessError with the pod's log if not."""
        ok = procs.wait_until(lambda: (pod.probe(kind) == 0) == want_ok or pod.proc.poll() is not None, timeout, 0.5)
        if pod.proc.poll() is not None and want_ok:
            raise HarnessError("%s exited %s:\n%s" % (pod.name, pod.proc.returncode, tail(pod.log)))
        if not ok:
            raise HarnessError("%s: %s still %s after %.0f s:\n%s" % (
                pod.name, kind, "failing" if want_ok else "passing", timeout, tail(pod.log)))

    def wait_ready(self):
        """Each pod's startupProbe, then readinessProbe, within the time its manifest grants."""
        for pod in self.pods.values():
            for kind in ("startupProbe", "readinessProbe"):
                self.wait_probe(pod, kind, timeout=probe_budget(pod.container.get(kind)))

    # -- inspection
    def master_pod(self):
        return next(p for p in self.pods.values() if m.pod_invocation(p.container) is None)

    def graph(self, from_pod=None):
        pod = from_pod or self.master_pod()
        return pod.exec_json([sys.executable, os.path.join(HERE, "graph_check.py"), "state"])

    def master_pid(self):
        return self.master_pod().exec_json([sys.executable, os.path.join(HERE, "graph_check.py"), "master"])["pid"]

    def echo(self, pod, topic, timeout=15.0):
        return pod.exec_json([sys.executable, os.path.join(HERE, "graph_check.py"), "echo", topic,
                              "--timeout", str(timeout)], timeout=timeout + 20)

    # -- the onboard side, through the link emulator only
    def tunnel_endpoint(self):
        """(pod ip, port) behind the UDP Service: selector -> pod, targetPort -> container port."""
        (svc,) = [s for s in m.of_kind(self.objs, "Service") if s["spec"].get("type") in ("NodePort", "LoadBalancer")]
        (port,) = svc["spec"]["ports"]
        (d,) = m.pods_selected(self.objs, svc["spec"]["selector"])
        target = port.get("targetPort", port["port"])
        if not isinstance(target, int):
            target = next(p["containerPort"] for p in m.main_container(d)["ports"] if p.get("name") == target)
        return self.pods[d["metadata"]["name"]].ip, target

    def onboard_site(self, drone_ns, env):
        """Where the drone's master and onboard.launch run: this checkout, in the drone's namespace."""
        from netns_flight import ENTRYPOINT, Site

        return Site(env, tuple(exec_prefix(drone_ns) + [ENTRYPOINT]))

    def add_link_and_drone(self):
        link = self.net.host("link", LINK_EDGE_IP)
        drone = self.net.point_to_point("drone", DRONE_IP, link, LINK_DRONE_IP)
        self.net.write_etc(link, [])
        self.net.write_etc(drone, [])
        self.extra = {"link": link, "drone": drone}
        return link, drone



def find_devel():
    for p in os.environ.get("CMAKE_PREFIX_PATH", "").split(":"):
        if p and os.path.isfile(os.path.join(p, "setup.bash")) and os.path.isdir(os.path.join(p, "lib", "paced5g_control")):
            return p
    raise HarnessError("no devel space with paced5g_control on CMAKE_PREFIX_PATH: source scripts/env.sh first")


def runnable(pod, devel):
    """None if this checkout has what the pod runs, else what is missing."""
    inv = m.pod_invocation(pod.container)
    if inv is None:
        return None
    params, pkg, exe, _ = inv
    missing = []
    if not os.access(os.path.join(devel, "lib", pkg, exe), os.X_OK):
        missing.append("%s/%s" % (pkg, exe))
    data = pod.h.configmaps.get(next(v["configMap"]["name"] for v in pod.spec["volumes"] if "configMap" in v), {})
    missing += [os.path.basename(p) for p in params if os.path.basename(p) not in data]
    return ", ".join(missing) or None


def new_tunnel_secret():
    """What `k8s/README.md` has the operator create: a fresh key, never written to the checkout."""
    return {"paced5g-tunnel-key": {"tunnel.key": (binascii.hexlify(os.urandom(32)).decode() + "\n").encode()}}
