"""One pod the way a kubelet and the image would run it, as processes in a network namespace.

From the rendered Deployment: its container's command, args and env exactly as rendered, with
only what a kubelet and an image would supply filled in:
  - `valueFrom.fieldRef` (status.podIP -> the pod's address, metadata.*), secretKeyRef, configMapKeyRef;
  - volumes (ConfigMap, Secret, emptyDir) materialised in a per-pod directory, and each
    mountPath in the command, args and env rewritten to it;
  - image paths of files the Dockerfile COPYs from this checkout -> those files, and the image's
    build products (install space, solver cache) -> this checkout's counterparts (the cluster's
    ``built_paths``), so nodes run from devel/.
Init containers run to completion first; probes are the manifests' exec commands, run in the
pod's namespace. Processes start and stop through the mission's process helper.
"""
import json
import os
import re
import subprocess

import manifests as m
from netns import LINK_EDGE_IP, HarnessError, exec_prefix

from paced5g_sim.mission import procs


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
                path = os.path.join(d, it["path"])
                with open(path, "wb") as f:
                    value = data[it["key"]]
                    f.write(value if isinstance(value, bytes) else value.encode())
                os.chmod(path, it.get("mode", src.get("defaultMode", 0o644)))   # as a kubelet does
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
        return exec_prefix(self.ns) + [self.translate(container, a) for a in argv]

    def exec_argv(self, argv):
        """`kubectl exec` of a harness command: only image programs are mapped, its own paths are kept."""
        return exec_prefix(self.ns) + [m.to_workspace(a) or a for a in argv]

    def exec_env(self):
        """The environment of a harness command run with exec_argv (the main container's)."""
        return self.env(self.container)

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
        res = subprocess.run(self.exec_argv(argv), env=self.exec_env(),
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



def probe_budget(spec, floor=30.0):
    """Seconds a kubelet waits before giving up on a probe: delay + period x failureThreshold."""
    if not spec:
        return floor
    return max(floor, spec.get("initialDelaySeconds", 0) + spec.get("periodSeconds", 10) * spec.get("failureThreshold", 3))
