"""Rendered Kubernetes manifests and the Dockerfile, read the way the deploy tests need them.

Shared by the offline tests and the netns harness, so that both look at exactly what
`kubectl apply -k` would send and what `docker build` would copy.
"""
import fnmatch
import os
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


def kubectl():
    return shutil.which("kubectl")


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
