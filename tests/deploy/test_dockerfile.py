"""Static checks of docker/Dockerfile (no Docker engine here): it parses, what it copies exists,
and every program the manifests run is in the image, coming from this checkout."""
import ast
import json
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import manifests as m
import pytest

# The heavy checks (rosdep, catkin) run once, in the sourced ROS environment, not again in the
# ROS-free Python 3.8 pass of scripts/run_tests.sh (which unsets CMAKE_PREFIX_PATH).
needs_ros_env = pytest.mark.skipif(not os.environ.get("CMAKE_PREFIX_PATH"),
                                   reason="needs the sourced ROS environment (scripts/env.sh)")

# Programs the pods run that come from ROS itself, with the rosdep key that brings them.
FROM_ROS = {"roscore": "roslaunch"}
# ...and from every base image (coreutils), with the image-built path they read.
FROM_BASE = {"cp": "/opt/paced5g/solver-cache"}


def _read(rel):
    with open(os.path.join(m.ROOT, rel)) as f:
        return f.read()


def _run_steps(stage):
    stage_of, out = None, []
    for _, ins, arg in m.dockerfile_instructions():
        if ins == "FROM":
            stage_of = arg.split()[-1]
        elif ins == "RUN" and stage_of == stage:
            out.append(arg)
    return out


def test_stages_and_bases():
    ins = m.dockerfile_instructions()
    assert ins[0][1] == "ARG" and ins[0][2] == "BASE_IMAGE=ros:noetic-ros-base"
    parents = m.stage_parents()
    assert parents["deps"] == parents["runtime"] == "${BASE_IMAGE}"
    assert parents["edge"] == parents["onboard"] == "runtime"  # the slim stage, not the build one
    assert {"build-edge", "build-onboard"} <= set(parents)
    assert "debian:bookworm" in _read("docker/Dockerfile") and "debian:bookworm" in _read("docker/README.md")


def test_every_copy_source_exists_in_the_build_context():
    stages = []
    for stage, srcs, _dest, frm in m.copies():
        if frm is not None:
            assert frm in stages, "COPY --from=%s before that stage" % frm
            continue
        for s in srcs:
            assert os.path.exists(os.path.join(m.ROOT, s)), s
            assert m.dockerignore_includes(s), "%s is excluded by docker/Dockerfile.dockerignore" % s
        if stage not in stages:
            stages.append(stage)
    assert not m.dockerignore_includes("build/x") and not m.dockerignore_includes(".venv/bin/python")


def test_entrypoint_user_and_workspace_scripts():
    final = {}
    stage = None
    for _, ins, arg in m.dockerfile_instructions():
        if ins == "FROM":
            stage = arg.split()[-1]
        elif ins in ("ENTRYPOINT", "USER"):
            final.setdefault(stage, {})[ins] = arg
    assert final["runtime"]["ENTRYPOINT"] == '["/ros_entrypoint.sh"]'
    for target in ("edge", "onboard"):
        uid = final[target]["USER"].split(":")[0]
        assert uid.isdigit() and int(uid) != 0, target
    entry = m.to_workspace("/ros_entrypoint.sh")
    assert entry and os.access(entry, os.X_OK)
    text = _read(os.path.relpath(entry, m.ROOT))
    assert "setup.bash" in text and 'exec "$@"' in text


def _manifest_programs(objs):
    """(deployment, program path or name) for every command a container or probe runs."""
    for d in m.of_kind(objs, "Deployment"):
        spec = m.pod_spec(d)
        for c in spec["containers"] + spec.get("initContainers", []):
            argv = list(c.get("command", [])) + list(c.get("args", []))
            yield d, argv[0]
            if argv[0] == "/ros_entrypoint.sh":
                yield d, argv[1]
            for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
                if probe in c:
                    yield d, c[probe]["exec"]["command"][0]


@pytest.mark.skipif(m.kubectl() is None, reason="kubectl is not installed (it renders the kustomizations)")
def test_every_program_a_manifest_runs_is_in_the_image():
    keys = re.search(r'EXTRA_KEYS="([^"]*)"', _read("docker/install_deps.sh")).group(1).split()
    seen = set()
    for d, prog in _manifest_programs(m.render("k8s/base")):
        seen.add(prog)
        if prog in FROM_ROS:
            assert FROM_ROS[prog] in keys, prog
            continue
        if prog in FROM_BASE:
            built = [dest for st, _s, dest, frm in m.copies() if st == "edge" and frm]
            assert FROM_BASE[prog] in built, "%s reads %s, which the edge image does not have" % (prog, FROM_BASE[prog])
            continue
        local = m.to_workspace(prog)
        assert local, "%s runs %s, which the image does not COPY" % (d["metadata"]["name"], prog)
        assert os.access(local, os.X_OK), local
    assert {"/ros_entrypoint.sh", m.POD_ENTRYPOINT, m.PROBE, "roscore"} <= seen


def _cmake_programs(pkg):
    text = _read("src/%s/CMakeLists.txt" % pkg)
    block = re.search(r"catkin_install_python\((.*?)\)", text, re.S)
    return set(re.findall(r"nodes/([\w-]+)", block.group(1))) if block else set()


@pytest.mark.skipif(m.kubectl() is None, reason="kubectl is not installed (it renders the kustomizations)")
@pytest.mark.parametrize("deploy", ["trajectory-generator", "state-estimator", "mpc", "optimizer", "udp-tunnel"])
def test_node_a_pod_starts_exists_and_is_installed(deploy):
    d = m.by_name(m.render("k8s/base"), "Deployment")[deploy]
    _params, pkg, exe, _args = m.pod_invocation(m.main_container(d))
    node = os.path.join(m.ROOT, "src", pkg, "nodes", exe)
    if not os.path.exists(node):
        pytest.skip("contract node %s/%s not in the workspace yet" % (pkg, exe))
    assert os.access(node, os.X_OK)
    assert exe in _cmake_programs(pkg), "%s/CMakeLists.txt does not install nodes/%s" % (pkg, exe)
    whitelist = [s for s in _run_steps("build-edge") if "catkin_install.sh" in s]
    assert whitelist and pkg in whitelist[0], "the edge image does not build %s" % pkg


def test_image_default_commands_name_existing_launch_files():
    stage, cmds = None, {}
    for _, ins, arg in m.dockerfile_instructions():
        if ins == "FROM":
            stage = arg.split()[-1]
        elif ins == "CMD":
            cmds[stage] = json.loads(arg)
    assert cmds["edge"] == ["roscore", "-p", "11311"]
    launch = [c for c in cmds.values() if c[0] == "roslaunch"]
    assert launch, cmds
    for _, pkg, name in launch:
        path = os.path.join(m.ROOT, "src", pkg, "launch", name)
        if not os.path.exists(path):
            pytest.skip("%s/launch/%s is not written yet" % (pkg, name))
        assert pkg in [s for s in _run_steps("build-onboard") if "catkin_install.sh" in s][0]


def test_pip_runtime_names_are_pinned_in_requirements():
    pins = dict(ln.strip().split("==") for ln in _read("requirements.txt").splitlines()
                if ln.strip() and not ln.startswith("#"))
    names = [ln.strip() for ln in _read("docker/requirements-runtime.txt").splitlines()
             if ln.strip() and not ln.startswith("#")]
    assert names and all(n in pins for n in names), (names, sorted(pins))


def test_only_the_edge_build_installs_the_pypi_packages():
    """casadi is the solver's: the drone's image (tunnel and simulator) carries no solver."""
    pip = {st: [r for r in _run_steps(st) if "pip install" in r] for st in ("deps", "build-edge", "build-onboard")}
    assert len(pip["build-edge"]) == 1 and "requirements-runtime.txt" in pip["build-edge"][0]
    assert pip["deps"] == [] and pip["build-onboard"] == []


def test_solver_cache_step_names_an_existing_module():
    step = [s for s in _run_steps("build-edge") if "--build /opt/paced5g/solver-cache" in s]
    assert len(step) == 1
    module = re.search(r"python3 -m ([\w.]+)", step[0]).group(1)
    path = os.path.join(m.ROOT, "src", module.split(".")[0], "src", *module.split(".")) + ".py"
    if not os.path.exists(path) or "--build" not in _read(os.path.relpath(path, m.ROOT)):
        pytest.skip("%s has no --build entry point yet (the optimizer's precompile step)" % module)
    for cfg in re.findall(r"/opt/paced5g/install/share/(\w+)/config/([\w.]+)", step[0]):
        assert os.path.exists(os.path.join(m.ROOT, "src", cfg[0], "config", cfg[1])), cfg


def _image_packages(image):
    """The catkin packages an image holds: its build stage's whitelist."""
    step = [s for s in _run_steps("build-" + image) if "catkin_install.sh" in s][0]
    return set(re.search(r'"([^"]+)"', step).group(1).split(";"))


def _install_step(image):
    (step,) = [s for s in _run_steps(image) if "install_deps.sh" in s and " exec /tmp/pkgs" in s]
    return step


def _skipped_keys(image):
    found = re.search(r'--skip-keys "([^"]*)"', _install_step(image))
    return set(found.group(1).split()) if found else set()


def test_each_image_installs_the_run_time_dependencies_of_its_own_packages_only():
    assert not [s for s in _run_steps("runtime") if "install_deps.sh" in s], "the shared stage installs for both images"
    for image in ("edge", "onboard"):
        manifests = {dest.split("/")[-2] for st, _s, dest, frm in m.copies()
                     if st == image and frm is None and dest.startswith("/tmp/pkgs/")}
        assert manifests == _image_packages(image), image
        _install_step(image)
    assert not _skipped_keys("edge")


def _python_imports(path):
    with open(path, encoding="utf-8") as f:
        tree = ast.parse(f.read(), path)
    for node in ast.walk(tree):  # function-local imports too
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
            yield from ("%s.%s" % (node.module, a.name) for a in node.names)


def _reachable_imports(files):
    """Top-level names of every module imported from ``files``, following the workspace's own
    modules (src/<pkg>/src/<pkg>/...) transitively."""
    todo, seen, tops = list(files), set(), set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for mod in _python_imports(path):
            parts = mod.split(".")
            tops.add(parts[0])
            base = os.path.join(m.ROOT, "src", parts[0], "src", *parts)
            todo += [p for p in (base + ".py", os.path.join(base, "__init__.py")) if os.path.isfile(p)]
            if len(parts) > 1:  # importing a submodule runs its package's __init__ first
                init = os.path.join(os.path.dirname(base), "__init__.py")
                todo += [init] if os.path.isfile(init) else []
    return tops


# rosdep keys whose Python module has another name
KEY_MODULES = {"python3-matplotlib": "matplotlib", "python3-yaml": "yaml", "python3-numpy": "numpy"}


def test_the_onboard_image_leaves_the_test_bench_dependencies_out():
    """The onboard image skips the report's and the mission's keys, each a dependency the drone
    does not run: no node of the image's packages reaches its module."""
    skipped = _skipped_keys("onboard")
    assert {"rosbag", "python3-matplotlib", "paced5g_control"} <= skipped
    declared = set()
    for pkg in _image_packages("onboard"):
        root = ET.parse(os.path.join(m.ROOT, "src", pkg, "package.xml")).getroot()
        declared |= {e.text.strip() for k in ("depend", "exec_depend") for e in root.findall(k)}
    assert skipped <= declared, "skipped keys nobody declares: %s" % sorted(skipped - declared)
    nodes = [os.path.join(m.ROOT, "src", pkg, "nodes", exe) for pkg in _image_packages("onboard")
             for exe in _cmake_programs(pkg)]
    used = _reachable_imports(nodes)
    assert nodes and "rospy" in used
    needed = {k for k in skipped if KEY_MODULES.get(k, k) in used}
    assert not needed, "the drone's nodes import what the onboard image skips: %s" % sorted(needed)


def _simulate_install(mode, path, skip=()):
    """The system packages install_deps.sh would install (``--simulate``) for the catkin packages under path."""
    flags = ["--skip-keys", " ".join(sorted(skip))] if skip else []
    res = subprocess.run(["bash", os.path.join(m.ROOT, "docker", "install_deps.sh"), "--simulate"] + flags + [mode, path],
                         cwd=m.ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=120)
    assert res.returncode == 0, res.stdout
    pkgs = set(re.findall(r"apt-get install -y (\S+)", res.stdout))
    return pkgs | set(re.search(r"^apt-get install (.*)$", res.stdout, re.M).group(1).split())


debian12 = pytest.mark.skipif(
    not os.path.exists("/usr/share/python3-rosdep2/debian.yaml") or os.path.exists("/opt/ros/noetic"),
    reason="needs Debian 12 with python3-rosdep2 (the debian:bookworm image path)")


@needs_ros_env
@debian12
def test_rosdep_resolves_every_key_on_debian12():
    for mode in ("build", "exec"):
        pkgs = _simulate_install(mode, "src")
        assert {"python3-rospy", "python3-numpy", "python3-rosmaster", "rosout"} <= pkgs, sorted(pkgs)
        if mode == "build":
            assert {"catkin", "ros-message-generation"} <= pkgs
        policy = subprocess.run(["apt-cache", "policy"] + sorted(pkgs), stdout=subprocess.PIPE,
                                text=True, timeout=120).stdout
        candidates = dict(re.findall(r"^(\S+):\n\s+Installed: .*\n\s+Candidate: (\S+)", policy, re.M))
        unknown = [p for p in sorted(pkgs) if candidates.get(p, "(none)") == "(none)"]
        assert not unknown, "no such Debian 12 package: %s" % unknown


@needs_ros_env
@debian12
def test_rosdep_installs_no_report_package_into_the_onboard_image(tmp_path):
    """What the onboard stage's RUN does: only its packages' manifests, its keys skipped."""
    for pkg in _image_packages("onboard"):
        (tmp_path / pkg).mkdir()
        shutil.copy(os.path.join(m.ROOT, "src", pkg, "package.xml"), str(tmp_path / pkg / "package.xml"))
    onboard = _simulate_install("exec", str(tmp_path), skip=_skipped_keys("onboard"))
    assert {"python3-rospy", "python3-numpy", "python3-roslaunch"} <= onboard, sorted(onboard)
    assert not onboard & {"python3-matplotlib", "python3-rosbag", "rosbag", "python3-catkin", "catkin"}, sorted(onboard)
    workstation = _simulate_install("exec", "src")
    assert {"python3-matplotlib", "python3-rosbag"} <= workstation, sorted(workstation)


@needs_ros_env
@pytest.mark.skipif(shutil.which("catkin_make") is None, reason="needs catkin (ROS) to build the install space")
def test_install_space_holds_what_the_edge_pods_run(tmp_path):
    step = [s for s in _run_steps("build-edge") if "catkin_install.sh" in s][0]
    pkgs = re.search(r'"([^"]+)"', step).group(1)
    env = dict(os.environ, PACED5G_WS=m.ROOT, PACED5G_BUILD_DIR=str(tmp_path / "build"),
               PACED5G_PREFIX=str(tmp_path / "install"), PACED5G_PYTHON=shutil.which("python3"))
    res = subprocess.run(["bash", os.path.join(m.ROOT, "docker", "catkin_install.sh"), pkgs], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:]
    inst = tmp_path / "install"
    for pkg in pkgs.split(";"):
        if pkg == "paced5g_msgs":
            assert list((inst / "lib" / "python3" / "dist-packages" / "paced5g_msgs" / "msg").glob("_*.py"))
            continue
        for exe in _cmake_programs(pkg):
            assert os.access(str(inst / "lib" / pkg / exe), os.X_OK), (pkg, exe)
        for cfg in os.listdir(os.path.join(m.ROOT, "src", pkg, "config")):
            assert (inst / "share" / pkg / "config" / cfg).exists(), (pkg, cfg)
    assert not (inst / "lib" / "paced5g_sim").exists(), "the edge image must not carry the simulator"
