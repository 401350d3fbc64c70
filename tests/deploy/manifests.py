"""Rendered Kubernetes manifests and the Dockerfile, read the way the deploy tests need them.

Shared by the offline tests and the netns harness, so that both look at exactly what
`kubectl apply -k` would send and what `docker build` would copy.
"""
import fnmatch
import os
import re
import shlex
import shutil
import subprocess

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
K8S = os.path.join(ROOT, "k8s")
DOCKERFILE = os.path.join(ROOT, "docker", "Dockerfile")
POD_ENTRYPOINT = "/usr/local/bin/paced5g-pod"
PROBE = "/usr/local/bin/paced5g-probe"


def kustomizations():
    """The base and every overlay directory, relative to the checkout."""
    dirs = ["k8s/base"]
    overlays = os.path.join(K8S, "overlays")
    dirs += ["k8s/overlays/" + d for d in sorted(os.listdir(overlays))
             if os.path.isfile(os.path.join(overlays, d, "kustomization.yaml"))]
    return dirs


CLUSTER_KDIR = "k8s/cluster"  # the cluster-wide objects (PriorityClass), applied once, not per drone


def kubectl():
    return shutil.which("kubectl")


def kubernetes_validate():
    """The kubernetes_validate module with its schema files read once per process, not per object
    (it parses the ~MB definitions file on every call: 45 ms an object, 11 ms with this)."""
    import functools

    import kubernetes_validate as kv
    from kubernetes_validate import utils
    if not hasattr(utils.schema_contents, "cache_info"):
        utils.schema_contents = functools.lru_cache(maxsize=None)(utils.schema_contents)
    return kv


def render(kdir):
    """`kubectl kustomize DIR` as a list of objects (raises CalledProcessError on failure)."""
    out = subprocess.run([kubectl(), "kustomize", os.path.join(ROOT, kdir)], check=True,
                         capture_output=True, timeout=120).stdout
    return [d for d in yaml.safe_load_all(out) if d]


def of_kind(objs, kind):
    return [o for o in objs if o["kind"] == kind]


def by_name(objs, kind):
    return {o["metadata"]["name"]: o for o in of_kind(objs, kind)}


def pod_spec(deploy):
    return deploy["spec"]["template"]["spec"]


def main_container(deploy):
    (c,) = pod_spec(deploy)["containers"]  # the paper: one container per pod
    return c


def selects(selector, labels):
    return bool(selector) and all(labels.get(k) == v for k, v in selector.items())


def pods_selected(objs, selector):
    return [d for d in of_kind(objs, "Deployment") if selects(selector, d["spec"]["template"]["metadata"]["labels"])]


def pod_invocation(container):
    """(param files, package, executable, node args) of a container started by paced5g-pod, else None."""
    argv = list(container.get("command", [])) + list(container.get("args", []))
    if POD_ENTRYPOINT not in argv:
        return None
    rest = argv[argv.index(POD_ENTRYPOINT) + 1:]
    params = []
    while rest and rest[0] == "--params":
        params.append(rest[1])
        rest = rest[2:]
    return params, rest[0], rest[1], rest[2:]


def configmap_files(objs):
    """{key: text} of the ConfigMap that the pods mount as their parameter files."""
    (cm,) = of_kind(objs, "ConfigMap")
    return cm["data"]


def config_mount(deploy):
    """mountPath of the ConfigMap volume in the main container."""
    vols = {v["name"]: v for v in pod_spec(deploy).get("volumes", [])}
    for m in main_container(deploy).get("volumeMounts", []):
        if "configMap" in vols.get(m["name"], {}):
            return m["mountPath"].rstrip("/") + "/"
    return None



def all_containers(spec):
    """Every container of a pod spec: init, regular and ephemeral (admission checks them all)."""
    return spec.get("initContainers", []) + spec.get("containers", []) + spec.get("ephemeralContainers", [])



# ---- what the API server checks beyond the OpenAPI schema: names and labels ----
_DNS_LABEL = re.compile(r"^[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?$")
_DNS_SUBDOMAIN = re.compile(r"^(?=.{1,253}$)[a-z0-9]([a-z0-9-]*[a-z0-9])?(\.[a-z0-9]([a-z0-9-]*[a-z0-9])?)*$")
_LABEL_NAME = re.compile(r"^([A-Za-z0-9]([A-Za-z0-9._-]{0,61}[A-Za-z0-9])?)$")
_LABEL_VALUE = re.compile(r"^(([A-Za-z0-9]([A-Za-z0-9._-]{0,61}[A-Za-z0-9])?)?)$")
LABEL_NAMED = {"Namespace", "Service"}  # their names must be DNS-1123 labels, not just subdomains


def _label_key_ok(key):
    prefix, _, name = key.rpartition("/")
    return bool(_LABEL_NAME.match(name)) and (not prefix or bool(_DNS_SUBDOMAIN.match(prefix)))


def name_violations(obj):
    """[text] for each object name, namespace, label or selector the API server would refuse."""
    out, meta = [], obj["metadata"]
    rule = _DNS_LABEL if obj["kind"] in LABEL_NAMED else _DNS_SUBDOMAIN
    if not rule.match(meta["name"]):
        out.append("name %r" % meta["name"])
    if "namespace" in meta and not _DNS_LABEL.match(meta["namespace"]):
        out.append("namespace %r" % meta["namespace"])
    maps = [meta.get("labels") or {}]
    template = (obj.get("spec") or {}).get("template")
    if template:
        maps.append(template["metadata"].get("labels") or {})
        for c in all_containers(template["spec"]):
            if not _DNS_LABEL.match(c["name"]):
                out.append("container name %r" % c["name"])
            for p in c.get("ports", []):
                if "name" in p and not (len(p["name"]) <= 15 and _DNS_LABEL.match(p["name"])):
                    out.append("port name %r" % p["name"])
    for labels in maps:
        for k, v in labels.items():
            if not _label_key_ok(k) or not _LABEL_VALUE.match(str(v)):
                out.append("label %s=%s" % (k, v))
    for p in (obj.get("spec") or {}).get("ports", []) if obj["kind"] == "Service" else []:
        if "nodePort" in p and not 30000 <= p["nodePort"] <= 32767:
            out.append("nodePort %d outside the default range 30000-32767" % p["nodePort"])
    return out

# ---- Pod Security Standards, `restricted` (which includes `baseline`), as the API server's
# Pod Security Admission checks them: one rule per check of k8s.io/pod-security-admission/policy
# (its check_*.go, version `latest` as of its 2026-07 tree), Windows-only rules beyond hostProcess
# omitted, and stricter in one way: the exemptions of a pod with hostUsers: false are not granted.
BASELINE_CAPS = {"AUDIT_WRITE", "CHOWN", "DAC_OVERRIDE", "FOWNER", "FSETID", "KILL", "MKNOD", "NET_BIND_SERVICE",
                 "SETFCAP", "SETGID", "SETPCAP", "SETUID", "SYS_CHROOT"}
RESTRICTED_CAPS = {"NET_BIND_SERVICE"}
RESTRICTED_VOLUMES = {"configMap", "csi", "downwardAPI", "emptyDir", "ephemeral", "image", "persistentVolumeClaim",
                      "projected", "secret"}
SAFE_SYSCTLS = {"kernel.shm_rmid_forced", "net.ipv4.ip_local_port_range", "net.ipv4.ip_unprivileged_port_start",
                "net.ipv4.tcp_syncookies", "net.ipv4.ping_group_range", "net.ipv4.ip_local_reserved_ports",
                "net.ipv4.tcp_keepalive_time", "net.ipv4.tcp_fin_timeout", "net.ipv4.tcp_keepalive_intvl",
                "net.ipv4.tcp_keepalive_probes", "net.ipv4.tcp_rmem", "net.ipv4.tcp_wmem",
                "net.ipv4.tcp_slow_start_after_idle"}
SELINUX_TYPES = {"", "container_t", "container_init_t", "container_kvm_t", "container_engine_t"}
APPARMOR_TYPES = {"RuntimeDefault", "Localhost"}
SECCOMP_TYPES = {"RuntimeDefault", "Localhost"}


def restricted_violations(pod_metadata, spec):
    """[(rule, where)] of every way this pod template fails the restricted profile; [] if it passes."""
    out = []
    psc = spec.get("securityContext") or {}
    for key in ("hostNetwork", "hostPID", "hostIPC"):
        if spec.get(key):
            out.append(("host namespaces", key))
    for v in spec.get("volumes", []):
        kinds = [k for k in v if k != "name"]
        if not set(kinds) <= RESTRICTED_VOLUMES:
            out.append(("volume types", "volume %s: %s" % (v["name"], ",".join(kinds))))
    for name in (s["name"] for s in psc.get("sysctls", [])):
        if name not in SAFE_SYSCTLS:
            out.append(("sysctls", name))
    for key, anno in (pod_metadata.get("annotations") or {}).items():
        if key.startswith("container.apparmor.security.beta.kubernetes.io/") and \
                not (anno == "runtime/default" or anno.startswith("localhost/")):
            out.append(("AppArmor", key))
    pod_nonroot = psc.get("runAsNonRoot") is True
    pod_seccomp = (psc.get("seccompProfile") or {}).get("type")
    if pod_seccomp is not None and pod_seccomp not in SECCOMP_TYPES:
        out.append(("seccomp", "pod: %s" % pod_seccomp))
    for where, sc in [("pod", psc)] + [("container " + c["name"], c.get("securityContext") or {})
                                       for c in all_containers(spec)]:
        if (sc.get("windowsOptions") or {}).get("hostProcess"):
            out.append(("hostProcess", where))
        if sc.get("runAsUser") == 0:
            out.append(("runAsUser", where))
        se = sc.get("seLinuxOptions") or {}
        if se.get("type", "") not in SELINUX_TYPES or se.get("user") or se.get("role"):
            out.append(("SELinux", where))
        if "appArmorProfile" in sc and sc["appArmorProfile"].get("type") not in APPARMOR_TYPES:
            out.append(("AppArmor", where))
    for c in all_containers(spec):
        where, sc = "container " + c["name"], c.get("securityContext") or {}
        if sc.get("privileged"):
            out.append(("privileged", where))
        if sc.get("procMount", "Default") != "Default":
            out.append(("procMount", where))
        if any(p.get("hostPort") for p in c.get("ports", [])):
            out.append(("hostPort", where))
        handlers = [c.get(k) or {} for k in ("livenessProbe", "readinessProbe", "startupProbe")]
        handlers += [h or {} for h in (c.get("lifecycle") or {}).values()]
        if any((h.get(kind) or {}).get("host") for h in handlers for kind in ("httpGet", "tcpSocket")):
            out.append(("probe or lifecycle host", where))
        if sc.get("allowPrivilegeEscalation") is not False:
            out.append(("allowPrivilegeEscalation", where))
        nonroot = sc.get("runAsNonRoot")
        if nonroot is False or (nonroot is None and not pod_nonroot):
            out.append(("runAsNonRoot", where))
        seccomp = (sc.get("seccompProfile") or {}).get("type")
        if seccomp is not None and seccomp not in SECCOMP_TYPES:
            out.append(("seccomp", where))
        if seccomp is None and pod_seccomp is None:
            out.append(("seccomp", where + ": unset, and unset for the pod"))
        caps = sc.get("capabilities") or {}
        if "ALL" not in caps.get("drop", []):
            out.append(("capabilities drop ALL", where))
        added = set(caps.get("add", []))
        if not added <= BASELINE_CAPS:
            out.append(("capabilities (baseline)", "%s adds %s" % (where, ",".join(sorted(added - BASELINE_CAPS)))))
        if not added <= RESTRICTED_CAPS:
            out.append(("capabilities add", "%s adds %s" % (where, ",".join(sorted(added - RESTRICTED_CAPS)))))
    return out


# ---- resources: the QoS class the kubelet gives a pod (pkg/apis/core/v1/helper/qos) ----

def cpu_millis(q):
    """A CPU quantity ("1", "250m", 2, "0.5") in millicores."""
    q = str(q)
    return int(q[:-1]) if q.endswith("m") else int(round(float(q) * 1000))


_MEM_SUFFIX = {"Ki": 2 ** 10, "Mi": 2 ** 20, "Gi": 2 ** 30, "Ti": 2 ** 40, "k": 10 ** 3, "M": 10 ** 6, "G": 10 ** 9, "T": 10 ** 12}


def mem_bytes(q):
    """A memory quantity ("256Mi", "1G", 1048576) in bytes."""
    q = str(q)
    for suffix in sorted(_MEM_SUFFIX, key=len, reverse=True):
        if q.endswith(suffix):
            return int(float(q[:-len(suffix)]) * _MEM_SUFFIX[suffix])
    return int(float(q))


def qos_class(spec):
    """Guaranteed (every container, init ones too, has cpu and memory limits equal to its requests),
    BestEffort (none has any) or Burstable."""
    guaranteed, any_set = True, False
    for c in spec.get("initContainers", []) + spec.get("containers", []):
        res = c.get("resources") or {}
        lim, req = res.get("limits") or {}, dict(res.get("limits") or {}, **(res.get("requests") or {}))
        any_set = any_set or bool(req) or bool(lim)
        for r, value in (("cpu", cpu_millis), ("memory", mem_bytes)):
            if r not in lim or r not in req or value(req[r]) != value(lim[r]):
                guaranteed = False
    return "Guaranteed" if guaranteed else ("Burstable" if any_set else "BestEffort")


# ---- Dockerfile ----

def dockerfile_instructions(path=DOCKERFILE):
    """[(line number, INSTRUCTION, argument text)] with continuations joined, comments dropped."""
    out, buf, start = [], "", None
    with open(path) as f:
        for n, raw in enumerate(f, 1):
            line = raw.rstrip("\n")
            if not buf and (not line.strip() or line.lstrip().startswith("#")):
                continue
            if buf and line.lstrip().startswith("#"):
                continue
            if start is None:
                start = n
            if line.endswith("\\"):
                buf += line[:-1] + " "
                continue
            buf += line
            word, _, rest = buf.strip().partition(" ")
            out.append((start, word.upper(), rest.strip()))
            buf, start = "", None
    return out


def copies(path=DOCKERFILE):
    """[(stage, [sources], dest, from_stage or None)] for every COPY."""
    res, stage = [], None
    for _, ins, arg in dockerfile_instructions(path):
        if ins == "FROM":
            parts = arg.split()
            stage = parts[parts.index("AS") + 1] if "AS" in parts else parts[0]
        elif ins == "COPY":
            words = shlex.split(arg)
            flags = [w for w in words if w.startswith("--")]
            paths = [w for w in words if not w.startswith("--")]
            src_stage = next((f.split("=", 1)[1] for f in flags if f.startswith("--from=")), None)
            res.append((stage, paths[:-1], paths[-1], src_stage))
    return res


def stage_parents(path=DOCKERFILE):
    """{stage: the stage or image it is built FROM}, in file order."""
    res = {}
    for _, ins, arg in dockerfile_instructions(path):
        if ins == "FROM":
            parts = arg.split()
            res[parts[parts.index("AS") + 1] if "AS" in parts else parts[0]] = parts[0]
    return res


def stage_names(path=DOCKERFILE):
    return list(stage_parents(path))


def image_path_map(stage="edge", path=DOCKERFILE):
    """{path in the image: path in the checkout} for what the stage (and the stages it is built
    FROM) COPY from the build context. A directory source maps to the destination directory."""
    parents = stage_parents(path)
    chain = []
    while stage in parents:
        chain.append(stage)
        stage = parents[stage]
    res = {}
    for st, srcs, dest, frm in copies(path):
        if st not in chain or frm is not None:
            continue
        for s in srcs:
            local = os.path.join(ROOT, s.rstrip("/"))
            if os.path.isdir(local) or not dest.endswith("/"):
                res[dest.rstrip("/") if os.path.isdir(local) else dest] = local
            else:
                res[dest + os.path.basename(s)] = local
    return res


def to_workspace(image_path, stage="edge"):
    """The checkout file an absolute image path comes from (also inside a COPY'd directory), or None."""
    for dest, local in image_path_map(stage).items():
        if image_path == dest:
            return local
        if os.path.isdir(local) and image_path.startswith(dest + "/"):
            return os.path.join(local, image_path[len(dest) + 1:])
    return None


DOCKERIGNORE = os.path.join(ROOT, "docker", "Dockerfile.dockerignore")


def dockerignore_includes(rel, ignore=DOCKERIGNORE):
    """Whether the build context keeps `rel` under these .dockerignore rules (last match wins)."""
    keep = True
    with open(ignore) as f:
        patterns = [ln.strip() for ln in f if ln.strip() and not ln.startswith("#")]
    parts = rel.strip("/").split("/")
    prefixes = ["/".join(parts[:i]) for i in range(1, len(parts) + 1)]
    for p in patterns:
        neg = p.startswith("!")
        pat = p.lstrip("!").rstrip("/")
        if any(fnmatch.fnmatch(pre, pat) or fnmatch.fnmatch(pre, pat.replace("**/", "*/")) for pre in prefixes):
            keep = neg
    return keep
