"""The images docker/build.sh built, read and run here: their content, and pods that run from
them under the netns harness (cluster.py) instead of from the checkout.

An image pod is a kubelet.Pod whose containers run in the image's root file system (a buildah
working container, mounted) through image_pod.sh: the manifest's command, args and env exactly as
rendered, with no path translated (everything the pod runs is the image's own), the volumes
bind-mounted at their mountPaths, the image's ENV and working directory, the securityContext's
user, fsGroup, capabilities and read-only root. What the harness itself runs "in" a pod
(graph_check.py, the flight's recorder: `kubectl exec` of a test tool) still comes from the
checkout, with the pod's address and master.
"""
import json
import os
import re
import shutil
import subprocess
import time

import manifests as m
from cluster import Harness
from kubelet import Pod, probe_budget, tail
from netns import HarnessError, exec_prefix

HERE = os.path.dirname(os.path.abspath(__file__))
LAUNCHER = os.path.join(HERE, "image_pod.sh")
IMAGES_JSON = os.path.join(m.ROOT, ".paced5g", "images", "images.json")
TARGETS = ("edge", "onboard")


def buildah(*args, timeout=120):
    res = subprocess.run(["buildah"] + list(args), capture_output=True, text=True, timeout=timeout)
    if res.returncode != 0:
        raise HarnessError("buildah %s: %s" % (" ".join(args), res.stderr.strip()[-800:]))
    return res.stdout.strip()


def why_not_built(path=IMAGES_JSON):
    """None when docker/build.sh's images are in buildah's store, else why not."""
    if shutil.which("buildah") is None:
        return "no buildah on this machine"
    if os.geteuid() != 0:
        return "not root (buildah's store here is root's)"
    built = read_built(path)
    if built is None:
        return "no %s: run docker/build.sh first" % os.path.relpath(path, m.ROOT)
    for t in TARGETS:
        if t not in built:
            return "docker/build.sh did not build the %s image" % t
        res = subprocess.run(["buildah", "inspect", "--type", "image", built[t]["image"]], capture_output=True)
        if res.returncode != 0:
            return "%s is not in buildah's store: run docker/build.sh" % built[t]["image"]
    return None


def read_built(path=IMAGES_JSON):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


class Rootfs:
    """One image's root file system, mounted (a buildah working container), and its config."""

    def __init__(self, image):
        self.image = image
        info = json.loads(buildah("inspect", "--type", "image", image))
        cfg = (info.get("Docker") or {}).get("config") or info["OCIv1"]["config"]
        self.env = dict(e.split("=", 1) for e in cfg.get("Env") or [])
        self.user = cfg.get("User") or "0:0"
        self.workdir = cfg.get("WorkingDir") or "/"
        self.entrypoint = cfg.get("Entrypoint") or []
        self.cmd = cfg.get("Cmd") or []
        self.labels = cfg.get("Labels") or {}
        self.container = None
        self.path = None

    def __enter__(self):
        self.container = buildah("from", "--pull=never", "--quiet", self.image)
        self.path = buildah("mount", self.container)
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self):
        if self.container:
            subprocess.run(["buildah", "umount", self.container], capture_output=True, timeout=60)
            subprocess.run(["buildah", "rm", self.container], capture_output=True, timeout=60)
            self.container = self.path = None

    def file(self, path):
        """The host path of ``path`` in the image."""
        return os.path.join(self.path, path.lstrip("/"))

    def passwd(self):
        """{uid: (name, home)} from the image's /etc/passwd."""
        with open(self.file("/etc/passwd")) as f:
            rows = [ln.split(":") for ln in f.read().splitlines() if ln.strip()]
        return {int(r[2]): (r[0], r[5]) for r in rows}

    def mountpoint(self, path, is_file=False):
        """Create ``path`` in the working container's writable layer (a runtime does the same)."""
        host = self.file(path)
        if is_file:
            os.makedirs(os.path.dirname(host), exist_ok=True)
            if not os.path.exists(host):
                open(host, "a").close()
        else:
            os.makedirs(host, exist_ok=True)


class ImagePod(Pod):
    """A Pod whose containers run from its image's root file system (see the module docstring)."""

    def __init__(self, harness, deploy, ip):
        super().__init__(harness, deploy, ip)
        self.ready_s = {}
        self.security = self.spec.get("securityContext", {})
        self._own_volumes()

    def rootfs(self, container):
        return self.h.rootfs[re.split(r"[:@]", container["image"].split("/")[-1])[0]]

    def _own_volumes(self):
        """What a kubelet does with fsGroup: every volume group-owned by it, group-readable
        (and the writable ones group-writable, setgid), so that the pod's non-root user reads them."""
        gid = self.security.get("fsGroup")
        if gid is None:
            return
        writable = {v["name"] for v in self.spec.get("volumes", []) if "emptyDir" in v}
        for name, d in self.mounts.items():
            for base, _dirs, files in os.walk(d):
                for p in [base] + [os.path.join(base, f) for f in files]:
                    os.chown(p, 0, gid)
                    mode = os.stat(p).st_mode & 0o7777
                    add = 0o050 if os.path.isdir(p) else 0o040
                    if name in writable:
                        add |= 0o020 | (0o2000 if os.path.isdir(p) else 0)
                    os.chmod(p, mode | add)

    # -- no translation: the pod runs the image's own files
    def translate(self, container, text):
        return text

    def _user(self, container):
        sc = dict(self.security, **container.get("securityContext", {}))
        img_user = self.rootfs(container).user.split(":")
        uid = sc.get("runAsUser", int(img_user[0]))
        gid = sc.get("runAsGroup", int(img_user[1]) if len(img_user) > 1 else uid)
        return uid, gid, sc

    def env(self, container):
        """The image's ENV, then the container's (a runtime's order), HOME from the image's passwd."""
        fs = self.rootfs(container)
        rendered = super().env(container)
        names = [e["name"] for e in container.get("env", [])]
        env = dict(fs.env)
        env.update({k: rendered[k] for k in names})
        uid = self._user(container)[0]
        env.setdefault("HOME", fs.passwd().get(uid, ("", "/"))[1] or "/")
        env["HOSTNAME"] = self.name
        return env

    def exec_env(self):
        """`kubectl exec` of a test tool from the checkout: the checkout's environment, this pod's
        master and address."""
        env = Pod.env(self, self.container)
        env["ROS_HOME"] = os.path.join(self.dir, "exec-ros")
        return env

    def argv(self, container, argv=None):
        argv = argv if argv is not None else list(container.get("command", [])) + list(container.get("args", []))
        fs = self.rootfs(container)
        uid, gid, sc = self._user(container)
        opts = ["--root", fs.path, "--mnt", os.path.join(self.dir, "rootfs"), "--user", "%d:%d" % (uid, gid),
                "--workdir", container.get("workingDir", fs.workdir)]
        groups = [str(g) for g in [self.security.get("fsGroup")] + sc.get("supplementalGroups", []) if g is not None]
        if groups:
            opts += ["--groups", ",".join(groups)]
        caps = [c for c in sc.get("capabilities", {}).get("add", [])]
        if caps:
            opts += ["--caps", ",".join(c.lower() for c in caps)]
        if sc.get("readOnlyRootFilesystem"):
            opts.append("--ro")
        for mt in container.get("volumeMounts", []):
            fs.mountpoint(mt["mountPath"])
            opts += ["--bind", "%s:%s%s" % (self.mounts[mt["name"]], mt["mountPath"].rstrip("/") or "/",
                                            ":ro" if mt.get("readOnly") else "")]
        return exec_prefix(self.ns) + [LAUNCHER] + opts + ["--"] + argv


class ImageHarness(Harness):
    """The netns harness with pods from docker/build.sh's images: ``rootfs`` maps the manifests'
    image names (paced5g-edge, paced5g-onboard) to mounted root file systems."""

    pod_class = ImagePod

    def __init__(self, objs, rootfs, **kw):
        super().__init__(objs, **kw)
        self.rootfs = rootfs
        for fs in rootfs.values():
            for f in ("/etc/hosts", "/etc/resolv.conf"):
                fs.mountpoint(f, is_file=True)
        self.t_start = None

    def start_pods(self, init_timeout=60.0):
        self.t_start = time.monotonic()
        super().start_pods(init_timeout)

    def wait_ready(self):
        """Each pod's startupProbe, then readinessProbe, all pods at once (as a kubelet does): each
        pod's time from the bring-up's start to its first passing probe of each kind is kept."""
        def watch(pod):
            for kind in ("startupProbe", "readinessProbe"):
                self.wait_probe(pod, kind, timeout=probe_budget(pod.container.get(kind)))
                pod.ready_s[kind] = round(time.monotonic() - self.t_start, 2)

        self.each_pod_at_once(watch)

    def readiness(self):
        return {name: p.ready_s.get("readinessProbe") for name, p in self.pods.items()}

    def onboard_site(self, drone_ns, env):
        """The drone's master and onboard.launch from the onboard image (when given), as its user,
        read-only, with only the drone's tunnel key (group-readable, as a Secret volume with
        fsGroup), its ROS_HOME and a TMPDIR bound in at their own paths."""
        fs = self.rootfs.get("paced5g-onboard")
        if fs is None:
            return super().onboard_site(drone_ns, env)
        from paced5g_sim.mission.flight import Site

        uid, gid = (int(x) for x in fs.user.split(":"))
        key = os.path.join(self.workdir, "drone-tunnel.key")   # netns_flight._drone_key's, written already
        ros_home = env["ROS_HOME"]
        os.makedirs(ros_home, exist_ok=True)
        os.chown(ros_home, uid, gid)
        os.chown(key, 0, gid)
        os.chmod(key, 0o640)
        tmp = os.path.join(self.workdir, "drone-tmp")   # TMPDIR: catkin's setup.sh writes a temporary file
        os.makedirs(tmp, exist_ok=True)
        os.chmod(tmp, 0o1777)
        for path in (ros_home, tmp):
            fs.mountpoint(path)
        fs.mountpoint(key, is_file=True)
        run_env = dict(fs.env, HOME=fs.passwd()[uid][1], HOSTNAME="drone", TMPDIR=tmp,
                       **{k: env[k] for k in ("ROS_MASTER_URI", "ROS_IP", "ROS_HOME")})
        opts = ["--root", fs.path, "--mnt", os.path.join(self.workdir, "drone-rootfs"), "--user", fs.user,
                "--groups", str(gid), "--ro", "--workdir", fs.workdir,
                "--bind", "%s:%s:ro" % (key, key), "--bind", "%s:%s" % (ros_home, ros_home), "--bind", "%s:%s" % (tmp, tmp)]
        return Site(run_env, tuple(exec_prefix(drone_ns) + [LAUNCHER] + opts + ["--", "/ros_entrypoint.sh"]))


def pod_logs(h):
    return "\n".join("-- %s\n%s" % (n, tail(p.log)) for n, p in h.pods.items())


def image_size(path):
    """Bytes of the files of a root file system (no hard link counted twice)."""
    seen, total = set(), 0
    for base, _dirs, files in os.walk(path):
        for f in files:
            st = os.lstat(os.path.join(base, f))
            if (st.st_dev, st.st_ino) not in seen:
                seen.add((st.st_dev, st.st_ino))
                total += st.st_size
    return total

