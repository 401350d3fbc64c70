#!/usr/bin/env python3
"""Run the rendered edge manifests as processes in network namespaces: a cluster without a cluster.

Each Deployment becomes one "pod": its own network namespace with its own address on a private
bridge, and its container's command, args and env exactly as rendered, with only what a kubelet
and an image would supply filled in:
  - `valueFrom.fieldRef` (status.podIP -> the pod's address, metadata.*), secretKeyRef, configMapKeyRef;
  - volumes (ConfigMap, Secret, emptyDir) materialised in a per-pod directory, and each
    mountPath in the command, args and env rewritten to it;
  - image paths of files the Dockerfile COPYs from this checkout -> those files, and the image's
    install space -> this checkout's devel space (PACED5G_OVERLAY), so nodes run from devel/;
  - Service names (short and FQDN) -> the selected pods' addresses, through
    /etc/netns/<ns>/hosts, which `ip netns exec` bind-mounts over /etc/hosts.
Init containers run to completion first; probes are the manifests' exec commands, run in the
pod's namespace. The onboard side (its own master, the onboard tunnel, the simulator) lives in
another namespace that reaches the edge only through the link emulator, which runs in a third
namespace and relays UDP to the tunnel Service's endpoint (selector -> pod, targetPort).

Only namespaces, veths and /etc/netns entries this run creates are touched (named p5dep<pid>*),
all inside 10.213.0.0/16, and nothing is routed out. Everything is removed at exit, on failure
too; leftovers of a killed run (its pid gone) are removed at the next start.

  sudo python tests/deploy/netns_harness.py [--kustomization k8s/overlays/drone1] [--fly]
Needs root, iproute2, kubectl, and a built devel space (source scripts/env.sh).
"""
import argparse
import binascii
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time

import manifests as m
import procs

HERE = os.path.dirname(os.path.abspath(__file__))
POD_NET = "10.213.0"      # the pods' bridge: .1 is nobody, pods from .10, the link's edge side .250
DRONE_NET = "10.213.1"    # drone <-> link only
LINK_EDGE_IP = POD_NET + ".250"
LINK_DRONE_IP = DRONE_NET + ".1"
DRONE_IP = DRONE_NET + ".2"
LINK_LISTEN_PORT = 47100
IMAGE_INSTALL = "/opt/paced5g/install"
IMAGE_SOLVER_CACHE = "/opt/paced5g/solver-cache"
CLUSTER_DOMAIN = "svc.cluster.local"


class HarnessError(RuntimeError):
    """A pod did not come up, a probe did not answer, or the wiring is not as configured."""


class NotReady(Exception):
    """A step needs parts of the project that do not exist yet (the message lists them)."""


def sh(*argv, check=True):
    res = subprocess.run(list(argv), capture_output=True, text=True)
    if check and res.returncode != 0:
        raise HarnessError("%s: %s" % (" ".join(argv), res.stderr.strip()))
    return res


# ---------------------------------------------------------------- network namespaces

class Netns:
    """Namespaces, veths and /etc/netns files of one run; remove() undoes all of it."""

    def __init__(self, prefix):
        self.prefix = prefix
        self.names = []
        self.bridge_ns = self._add("net")
        sh("ip", "-n", self.bridge_ns, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", self.bridge_ns, "link", "set", "br0", "up")

    @staticmethod
    def remove_stale(base="p5dep"):
        """Namespaces of earlier runs of this harness whose process is gone."""
        for ns in sh("ip", "netns", "list").stdout.split("\n"):
            mt = re.match(r"^(%s(\d+))n\d+-\S+" % base, ns)
            if mt and not os.path.exists("/proc/%s" % mt.group(2)):
                sh("ip", "netns", "del", ns.split()[0], check=False)
        for d in glob.glob("/etc/netns/%s*" % base):
            mt = re.match(r"^%s(\d+)n\d+-" % base, os.path.basename(d))
            if mt and not os.path.exists("/proc/%s" % mt.group(1)):
                shutil.rmtree(d, ignore_errors=True)

    def _add(self, short):
        name = "%s-%s" % (self.prefix, short)
        sh("ip", "netns", "add", name)
        self.names.append(name)
        sh("ip", "-n", name, "link", "set", "lo", "up")
        return name

    def host(self, short, ip):
        """A namespace with `ip`/24 on the pod bridge."""
        name = self._add(short)
        port = "v%d" % len(self.names)
        sh("ip", "-n", self.bridge_ns, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", name)
        sh("ip", "-n", self.bridge_ns, "link", "set", port, "master", "br0", "up")
        sh("ip", "-n", name, "addr", "add", ip + "/24", "dev", "eth0")
        sh("ip", "-n", name, "link", "set", "eth0", "up")
        return name

    def point_to_point(self, short, ip, peer_ns, peer_ip, ifname="drone0"):
        """A namespace joined to peer_ns by one veth pair only (its own /24, no routes beyond)."""
        name = self._add(short)
        sh("ip", "-n", name, "link", "add", "eth0", "type", "veth", "peer", "name", ifname, "netns", peer_ns)
        sh("ip", "-n", name, "addr", "add", ip + "/24", "dev", "eth0")
        sh("ip", "-n", name, "link", "set", "eth0", "up")
        sh("ip", "-n", peer_ns, "addr", "add", peer_ip + "/24", "dev", ifname)
        sh("ip", "-n", peer_ns, "link", "set", ifname, "up")
        return name

    def write_etc(self, ns, hosts):
        """/etc/netns/NS/{hosts,resolv.conf}: the Service names, and no resolver to leak to."""
        d = os.path.join("/etc/netns", ns)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "hosts"), "w") as f:
            f.write("127.0.0.1 localhost\n::1 localhost\n")
            for ip, names in hosts:
                f.write("%s %s\n" % (ip, " ".join(names)))
        with open(os.path.join(d, "resolv.conf"), "w") as f:
            f.write("# netns harness: names come from hosts only\noptions timeout:1 attempts:1\n")

    def remove(self):
        for ns in reversed(self.names):
            sh("ip", "netns", "del", ns, check=False)
            shutil.rmtree(os.path.join("/etc/netns", ns), ignore_errors=True)
        self.names = []


# ---------------------------------------------------------------- pods

class Pod:
    """One Deployment's pod: namespace, address, volumes, containers as processes."""

    def __init__(self, harness, deploy, ip):
        self.h = harness
        self.deploy = deploy
        self.name = deploy["metadata"]["name"]
        self.namespace = deploy["metadata"]["namespace"]
        self.ip = ip
        self.spec = m.pod_spec(deploy)
        self.container = m.main_container(deploy)
        self.dir = os.path.join(harness.workdir, self.name)
        os.makedirs(self.dir)
        self.ns = None
        self.proc = None
        self.restarts = 0
        self.mounts = self._volumes()

    # -- what a kubelet and the image supply
    def _volumes(self):
        """{volume name: directory} with the ConfigMap/Secret keys as files, emptyDirs empty."""
        res = {}
        for v in self.spec.get("volumes", []):
            d = os.path.join(self.dir, "vol-" + v["name"])
            os.makedirs(d)
            if "configMap" in v:
                data = self.h.configmaps[v["configMap"]["name"]]
            elif "secret" in v:
                data = self.h.secrets[v["secret"]["secretName"]]
            else:
                data = {}
            src = v.get("configMap") or v.get("secret") or {}
            items = src.get("items") or [{"key": k, "path": k} for k in data]
            for it in items:
                with open(os.path.join(d, it["path"]), "wb") as f:
                    value = data[it["key"]]
                    f.write(value if isinstance(value, bytes) else value.encode())
            res[v["name"]] = d
        return res

    def _path_map(self, container):
        return [(mt["mountPath"].rstrip("/"), self.mounts[mt["name"]]) for mt in container.get("volumeMounts", [])]

    def translate(self, container, text):
        """Image paths in one argument or env value -> this checkout / this pod's volume dirs."""
        local = m.to_workspace(text)
        if local:
            return local
        for built, here in self.h.built_paths.items():  # what the image build makes, as this checkout has it
            if text == built or text.startswith(built + "/"):
                return here + text[len(built):]
        mounts = dict(self._path_map(container))
        if not mounts:
            return text
        # one pass, longest mountPath first, so a replacement is never rewritten again
        pattern = r"(?<![\w/.-])(%s)(?=/|$)" % "|".join(re.escape(k) for k in sorted(mounts, key=len, reverse=True))
        return re.sub(pattern, lambda mt: mounts[mt.group(1)], text)

    def env(self, container):
        env = dict(self.h.image_env)
        for e in container.get("env", []):
            if "value" in e:
                env[e["name"]] = self.translate(container, e["value"])
                continue
            ref = e["valueFrom"]
            if "fieldRef" in ref:
                env[e["name"]] = {"status.podIP": self.ip, "metadata.name": self.name,
                                  "metadata.namespace": self.namespace, "status.hostIP": LINK_EDGE_IP}[
                    ref["fieldRef"]["fieldPath"]]
            elif "secretKeyRef" in ref:
                env[e["name"]] = self.h.secrets[ref["secretKeyRef"]["name"]][ref["secretKeyRef"]["key"]].decode()
            else:
                env[e["name"]] = self.h.configmaps[ref["configMapKeyRef"]["name"]][ref["configMapKeyRef"]["key"]]
        return env

    def argv(self, container, argv=None):
        """`ip netns exec` of the container's command and args (or of a probe's command), translated."""
        argv = argv if argv is not None else list(container.get("command", [])) + list(container.get("args", []))
        return ["ip", "netns", "exec", self.ns] + [self.translate(container, a) for a in argv]

    def exec_argv(self, argv):
        """`kubectl exec` of a harness command: only image programs are mapped, its own paths are kept."""
        return ["ip", "netns", "exec", self.ns] + [m.to_workspace(a) or a for a in argv]

    # -- lifecycle
    def run_init(self, timeout):
        for c in self.spec.get("initContainers", []):
            log = os.path.join(self.dir, "init-%s.log" % c["name"])
            p = procs.start(self.argv(c), self.env(c), log)
            self.h.track(p)
            try:
                rc = p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                procs.stop(p)
                raise HarnessError("%s: init container %s did not finish in %.0f s" % (
                    self.name, c["name"], timeout)) from None
            if rc != 0:
                raise HarnessError("%s: init container %s exited %d: %s" % (self.name, c["name"], rc, tail(log)))

    def start(self):
        self.proc = procs.start(self.argv(self.container), self.env(self.container), self.log)
        self.h.track(self.proc)

    @property
    def log(self):
        return os.path.join(self.dir, "ros.log")

    def stop(self):
        if self.proc is not None:
            procs.stop(self.proc)

    def restart(self):
        """A container restart (same pod, same address; init containers do not run again)."""
        self.stop()
        self.restarts += 1
        self.start()

    def probe(self, kind):
        """Exit status of the container's `kind` probe (startupProbe, readinessProbe, livenessProbe)."""
        spec = self.container.get(kind)
        if spec is None:
            return 0
        argv = self.argv(self.container, spec["exec"]["command"])
        try:
            return subprocess.run(argv, env=self.env(self.container), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, timeout=spec.get("timeoutSeconds", 1) + 5).returncode
        except subprocess.TimeoutExpired:
            return -1

    def exec_json(self, argv, timeout=30):
        """`kubectl exec`: a command in this pod's namespace with its container's environment."""
        res = subprocess.run(self.exec_argv(argv), env=self.env(self.container),
                             capture_output=True, text=True, timeout=timeout)
        if res.returncode != 0:
            raise HarnessError("%s: %s failed: %s" % (self.name, " ".join(argv), res.stderr.strip()[-1500:]))
        return json.loads(res.stdout)


def tail(path, n=25):
    try:
        with open(path, errors="replace") as f:
            return "".join(f.readlines()[-n:])
    except OSError:
        return ""


# ---------------------------------------------------------------- the harness

class Harness:
    """The rendered objects of one kustomization, run as pods. Use as a context manager."""

    _runs = 0  # harnesses of this process so far: each names its namespaces p5dep<pid>n<run>-*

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
            pod = Pod(self, d, "%s.%d" % (POD_NET, 10 + i))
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

    def start_pods(self, init_timeout=60.0):
        """All pods at once, as a cluster does: each runs its init containers, then its container."""
        errors = []

        def bring_up(pod):
            try:
                pod.run_init(init_timeout)
                pod.start()
            except HarnessError as e:
                errors.append(str(e))

        threads = [threading.Thread(target=bring_up, args=(p,)) for p in self.pods.values()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        if errors:
            raise HarnessError("; ".join(errors))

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

    def add_link_and_drone(self):
        link = self.net.host("link", LINK_EDGE_IP)
        drone = self.net.point_to_point("drone", DRONE_IP, link, LINK_DRONE_IP)
        self.net.write_etc(link, [])
        self.net.write_etc(drone, [])
        self.extra = {"link": link, "drone": drone}
        return link, drone


def probe_budget(spec, floor=30.0):
    """Seconds a kubelet waits before giving up on a probe: delay + period x failureThreshold."""
    if not spec:
        return floor
    return max(floor, spec.get("initialDelaySeconds", 0) + spec.get("periodSeconds", 10) * spec.get("failureThreshold", 3))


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


# ---------------------------------------------------------------- steps (the test calls these)

def prove_wiring(h, report):
    """Pods that can run come up, find the master by Service name and each other by pod address."""
    h.create_pods()
    missing = {name: runnable(p, h.devel) for name, p in h.pods.items()}
    missing = {k: v for k, v in missing.items() if v}
    for name in missing:
        del h.pods[name]
    report["not_runnable_yet"] = missing
    t0 = time.monotonic()
    h.start_pods()
    h.wait_ready()
    report["ready_s"] = round(time.monotonic() - t0, 1)
    graph = h.graph()
    report["registered"] = {}
    for pod in h.pods.values():
        inv = m.pod_invocation(pod.container)
        if inv is None:
            continue
        node = "/" + inv[2]
        uri = graph["nodes"].get(node)
        if not uri or "//%s:" % pod.ip not in uri:
            raise HarnessError("master has %s at %s, expected the pod address %s" % (node, uri, pod.ip))
        report["registered"][node] = uri
    return graph


def prove_topic_between_pods(h, report, topic="/reference", publisher="trajectory-generator"):
    """A subscriber in another pod's namespace receives `topic` over TCPROS from the publisher pod."""
    others = [p for n, p in h.pods.items() if n not in (publisher, h.master_pod().name)] or [h.master_pod()]
    got = h.echo(others[0], topic)
    report["echo"] = dict(got, from_pod=others[0].name)
    if got["publisher"] != "/" + m.pod_invocation(h.pods[publisher].container)[2]:
        raise HarnessError("%s came from %s" % (topic, got["publisher"]))
    return got


def prove_master_restart_recovery(h, report):
    """Master restarted: every node's liveness probe fails (rospy does not re-register); after the
    container restarts a kubelet would do, all are registered and ready again."""
    master = h.master_pod()
    nodes = [p for p in h.pods.values() if p is not master]
    before = h.master_pid()
    master.restart()
    h.wait_probe(master, "readinessProbe")
    after = h.master_pid()
    if after == before:
        raise HarnessError("the master answering at ros-master:11311 is still the old one (pid %d)" % before)
    report["master_pids"] = [before, after]
    for p in nodes:
        if p.probe("livenessProbe") == 0:
            raise HarnessError("%s: liveness still passes although the restarted master does not know it" % p.name)
    for p in nodes:
        p.restart()
    for p in nodes:
        for kind in ("startupProbe", "readinessProbe"):
            h.wait_probe(p, kind, timeout=probe_budget(p.container.get(kind)))
    report["restart_recovery"] = sorted(p.name for p in nodes)


FLIGHT_NEEDS = ["paced5g_control/mpc", "paced5g_control/optimizer", "paced5g_tunnel/udp_tunnel",
                "paced5g_sim/crazyflie_sim", "paced5g_sim/link_emulator"]
# Euclidean tracking RMS of scenario 1 with the estimator on: the one-machine integration test's bound
# (paced5g_control/test/rostest/check_control.py asserts the same 5 cm).
TRACKING_RMS_BOUND = 0.05  # [m]
EDGE_TOPICS = ["/reference", "/uav/odometry", "/obstacle/odometry", "/cmd_stamped", "/cmd_old", "/delay",
               "/uav/predicted_state", "/obstacle/predicted_state", "/mpc/diagnostics", "/tunnel/stats"]
ONBOARD_TOPICS = ["/sim/ground_truth", "/uav/odometry", "/obstacle/odometry", "/cmd_vel", "/cmd_stamped",
                  "/tunnel/stats"]


def flight_missing(devel, objs):
    """What the closed-loop flight still needs from the project (empty when it can fly)."""
    missing = [x for x in FLIGHT_NEEDS if not os.access(os.path.join(devel, "lib", x), os.X_OK)]
    data = next(iter(m.of_kind(objs, "ConfigMap")))["data"]
    for d in m.of_kind(objs, "Deployment"):
        inv = m.pod_invocation(m.main_container(d))
        missing += [os.path.basename(p) for p in (inv[0] if inv else []) if os.path.basename(p) not in data]
    for launch in ("paced5g_tunnel/launch/tunnel.launch", "paced5g_sim/launch/sim.launch"):
        if not os.path.exists(os.path.join(m.ROOT, "src", launch)):
            missing.append(launch)
    return sorted(set(missing))


class Onboard:
    """The drone's side in its own namespace: its master, the onboard tunnel, the simulator."""

    def __init__(self, h, ns, key_file, scenario="scenario1"):
        self.h, self.ns = h, ns
        self.dir = os.path.join(h.workdir, "drone")
        os.makedirs(self.dir, exist_ok=True)
        self.env = dict(h.image_env, ROS_MASTER_URI="http://%s:11311" % DRONE_IP, ROS_IP=DRONE_IP,
                        ROS_HOME=os.path.join(self.dir, "ros"))
        self.key_file, self.scenario = key_file, scenario

    def run(self, name, argv):
        p = procs.start(["ip", "netns", "exec", self.ns, os.path.join(m.ROOT, "docker", "ros_entrypoint.sh")] + argv,
                        self.env, os.path.join(self.dir, name + ".log"))
        self.h.track(p)
        return p

    def start(self):
        self.run("master", ["roscore", "-p", "11311"])
        probe = subprocess.run(["ip", "netns", "exec", self.ns, sys.executable,
                                os.path.join(m.ROOT, "docker", "paced5g_probe.py"), "master", "--wait", "30"],
                               env=self.env, capture_output=True, text=True, timeout=60)
        if probe.returncode != 0:
            raise HarnessError("onboard master: %s" % probe.stderr)
        if os.path.exists(os.path.join(m.ROOT, "src", "paced5g_sim", "launch", "onboard.launch")):
            self.run("onboard", ["roslaunch", "paced5g_sim", "onboard.launch", "driver:=sim", "scenario:=" + self.scenario,
                                 "key_file:=" + self.key_file, "edge_host:=" + LINK_DRONE_IP,
                                 "edge_port:=%d" % LINK_LISTEN_PORT])
            return
        # until onboard.launch: the two launch files it includes
        self.run("tunnel", ["roslaunch", "paced5g_tunnel", "tunnel.launch", "role:=onboard",
                            "peer:=%s:%d" % (LINK_DRONE_IP, LINK_LISTEN_PORT), "key_file:=" + self.key_file])
        self.run("sim", ["roslaunch", "paced5g_sim", "sim.launch", "scenario:=" + self.scenario])


def fly_scenario1(h, report, flight_s=25.0, settle_s=5.0, profile="default"):
    """The closed loop through the tunnel and the link emulator, scored like the integration test:
    drone <-> link emulator (its own namespace) <-> the tunnel Service's endpoint <-> the pods.

    Records edge.bag in the master pod (as `kubectl exec` would), onboard.bag on the drone, the
    link's counters, then scores with paced5g_sim.report_run. Raises NotReady listing what is
    missing until every part exists.
    """
    missing = flight_missing(h.devel, h.objs)
    if missing:
        raise NotReady("the closed-loop flight needs: %s" % ", ".join(missing))
    from paced5g_sim import report_run

    run_dir = os.path.join(h.workdir, "run")
    os.makedirs(run_dir, exist_ok=True)
    # The relay binds its edge-side socket to the --listen host: with 0.0.0.0 the kernel gives
    # edge-bound datagrams the link's pod-network address, which the tunnel pod can answer.
    link, drone = h.add_link_and_drone()
    key_file = os.path.join(h.workdir, "drone-tunnel.key")
    with open(key_file, "wb") as f:
        f.write(h.secrets["paced5g-tunnel-key"]["tunnel.key"])
    os.chmod(key_file, 0o600)
    tip, tport = h.tunnel_endpoint()
    emu = procs.start(["ip", "netns", "exec", link, os.path.join(m.ROOT, "docker", "ros_entrypoint.sh"),
                       os.path.join(h.devel, "lib", "paced5g_sim", "link_emulator"), "--profile", profile, "--listen", "0.0.0.0:%d" % LINK_LISTEN_PORT,
                       "--edge", "%s:%d" % (tip, tport), "--stats-file", os.path.join(run_dir, "link.json")],
                      h.image_env, os.path.join(h.workdir, "link.log"))
    h.track(emu)
    master = h.master_pod()
    edge_rec = procs.start(master.exec_argv(["/ros_entrypoint.sh", "rosbag", "record", "-O",
                                             os.path.join(run_dir, "edge.bag")] + EDGE_TOPICS),
                           master.env(master.container), os.path.join(h.workdir, "edge-record.log"))
    h.track(edge_rec)
    onboard = Onboard(h, drone, key_file)
    onboard.start()
    board_rec = onboard.run("record", ["rosbag", "record", "-O", os.path.join(run_dir, "onboard.bag")] + ONBOARD_TOPICS)
    try:
        # the loop is closed once an edge command reaches the drone (cmd_vel alone may be the
        # onboard tunnel's zero-thrust unlock; cmd_stamped is only ever an edge command)
        first = onboard_echo(onboard, "/cmd_stamped", timeout=60.0)
        report["first_command"] = first
        time.sleep(flight_s)  # the flight itself: a fixed stretch of simulated mission time
    finally:
        for p in (board_rec, edge_rec, emu):
            procs.stop(p)
    with open(os.path.join(run_dir, "run.yaml"), "w") as f:
        f.write("name: netns-scenario1\nscenario: 1\ncompensation: true\nlink_profile: %s\nsettle: %s\n"
                % (profile, settle_s))
    rms = report_run.tracking_rms(run_dir)
    est = report_run.estimation_rms(run_dir)
    if rms is None:
        raise HarnessError("no tracking error computable from %s (bags: %s)" % (run_dir, os.listdir(run_dir)))
    report["tracking_rms_euc"] = rms["euc"]
    report["tracking"] = {k: rms[k] for k in ("x", "y", "z", "euc", "n")}
    report["estimation_rms_euc"] = est["euc"] if est else None
    report["delay"] = report_run.delay_summary(run_dir)
    report["command_rate"] = report_run.command_rate(run_dir)
    report["run_dir"] = run_dir


def onboard_echo(onboard, topic, timeout):
    res = subprocess.run(["ip", "netns", "exec", onboard.ns, os.path.join(m.ROOT, "docker", "ros_entrypoint.sh"),
                          sys.executable, os.path.join(HERE, "graph_check.py"), "echo", topic, "--timeout", str(timeout)],
                         env=onboard.env, capture_output=True, text=True, timeout=timeout + 30)
    if res.returncode != 0:
        raise HarnessError("no %s on the drone within %.0f s: %s\ntunnel: %s\nlink: %s" % (
            topic, timeout, res.stderr[-800:], tail(os.path.join(onboard.dir, "onboard.log")) or
            tail(os.path.join(onboard.dir, "tunnel.log")),
            tail(os.path.join(onboard.h.workdir, "link.log"))))
    return json.loads(res.stdout)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kustomization", default="k8s/overlays/drone1")
    ap.add_argument("--fly", action="store_true", help="also fly scenario 1 (needs every node)")
    ap.add_argument("--workdir", help="keep pod logs and volumes here")
    args = ap.parse_args(argv)
    report = {"kustomization": args.kustomization}
    objs = m.render(args.kustomization)
    with Harness(objs, workdir=args.workdir, secrets=new_tunnel_secret()) as h:
        try:
            prove_wiring(h, report)
            if "trajectory-generator" in h.pods:
                prove_topic_between_pods(h, report)
            prove_master_restart_recovery(h, report)
            if args.fly:
                fly_scenario1(h, report)
        except NotReady as e:
            report["flight"] = str(e)
        finally:
            report["workdir"] = h.workdir
            print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
