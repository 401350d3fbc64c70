"""The images docker/build.sh built (issue #15), opened and run: what each holds, who it runs as,
and the six edge pods started from the edge image under the netns harness, flying scenario 1.

Run by the image step of scripts/run_tests.sh, right after docker/build.sh (PACED5G_IMAGE_TESTS=1):
elsewhere the images may be stale or absent, so the module skips itself."""
import json
import os
import re
import shutil
import subprocess

import manifests as m
import pytest

if os.environ.get("PACED5G_IMAGE_TESTS") != "1":
    pytest.skip("the image step of scripts/run_tests.sh runs these, after docker/build.sh "
                "(PACED5G_IMAGE_TESTS=1 python -m pytest tests/deploy/test_images.py)", allow_module_level=True)

import images  # noqa: E402 - after the skip

why = images.why_not_built()
if why:
    pytest.skip("no built images: %s" % why, allow_module_level=True)

BUILT = images.read_built()
USER = "10001:10001"
# What the drone's image must not hold: the report's and the mission's (plotting, bags, the
# controller) and no compiler in either final image.
REPORT_MODULES = ("matplotlib", "rosbag", "paced5g_control", "casadi")
REPORT_DEBS = ("python3-matplotlib", "python3-rosbag", "python3-casadi")
BUILD_DEBS = ("gcc", "g++", "cmake", "build-essential", "catkin")
SIZE_LIMIT = 1.5e9   # [B] of either image: a base of ~120 MB, ROS and Python well below this


@pytest.fixture(scope="module")
def edge():
    with images.Rootfs(BUILT["edge"]["image"]) as fs:
        yield fs


@pytest.fixture(scope="module")
def onboard():
    with images.Rootfs(BUILT["onboard"]["image"]) as fs:
        yield fs


def _installed_debs(fs):
    with open(fs.file("/var/lib/dpkg/status")) as f:
        blocks = f.read().split("\n\n")
    out = set()
    for b in blocks:
        name = re.search(r"^Package: (\S+)", b, re.M)
        if name and re.search(r"^Status: install ok installed", b, re.M):
            out.add(name.group(1))
    return out


def run_in(fs, tmp_path, argv, read_only=True):
    """``argv`` in the image's root file system, as its user (image_pod.sh in a private mount
    namespace), with an empty /tmp as the pods have. CompletedProcess, text output."""
    env = dict(fs.env, HOME="/tmp")
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    tmp.chmod(0o1777)
    cmd = ["unshare", "--mount", "--propagation", "slave", images.LAUNCHER, "--root", fs.path,
           "--mnt", str(tmp_path / "rootfs"), "--user", fs.user, "--workdir", fs.workdir, "--bind", "%s:/tmp" % tmp]
    cmd += ["--ro", "--"] if read_only else ["--"]
    for f in ("/etc/hosts", "/etc/resolv.conf"):
        fs.mountpoint(f, is_file=True)
    return subprocess.run(cmd + list(argv), env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("target", images.TARGETS)
def test_both_images_run_as_the_non_root_user(target, request, tmp_path):
    fs = request.getfixturevalue(target)
    assert fs.user == USER, fs.user
    name, home = fs.passwd()[10001]
    assert name == "paced5g" and home == "/home/paced5g"
    # a writable root file system here: only the file permissions keep the user out of the image's files
    res = run_in(fs, tmp_path, ["sh", "-c", "id -u; id -g; for d in /opt/paced5g/install /opt/paced5g/venv /usr; do "
                                "touch $d/.w 2>/dev/null && echo writable || echo denied; done"], read_only=False)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["10001", "10001", "denied", "denied", "denied"], res.stdout
    assert fs.entrypoint == ["/ros_entrypoint.sh"]


@pytest.mark.parametrize("target", images.TARGETS)
def test_no_compiler_or_build_tree_in_either_image(target, request):
    fs = request.getfixturevalue(target)
    debs = _installed_debs(fs)
    assert not debs & set(BUILD_DEBS), sorted(debs & set(BUILD_DEBS))
    assert not os.path.exists(fs.file("/ws")), "the build stage's workspace is in the final image"
    assert os.path.isfile(fs.file("/opt/paced5g/install/setup.bash"))


def test_the_onboard_image_holds_no_report_or_plotting_dependencies(onboard, tmp_path):
    debs = _installed_debs(onboard)
    assert not debs & set(REPORT_DEBS), sorted(debs & set(REPORT_DEBS))
    probe = ("import importlib.util as u, sys\n"
             "print(' '.join(n for n in sys.argv[1:] if u.find_spec(n) is not None))")
    res = run_in(onboard, tmp_path, ["/ros_entrypoint.sh", "python3", "-c", probe, "rospy", "paced5g_msgs",
                                     "paced5g_tunnel", "paced5g_sim", *REPORT_MODULES])
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["rospy", "paced5g_msgs", "paced5g_tunnel", "paced5g_sim"], res.stdout
    assert not os.path.exists(onboard.file("/opt/paced5g/solver-cache"))
    assert os.access(onboard.file("/opt/paced5g/install/lib/paced5g_sim/crazyflie_sim"), os.X_OK)


def test_the_edge_image_holds_the_solver_cache_and_the_pods_programs(edge, tmp_path):
    cache = edge.env.get("PACED5G_SOLVER_CACHE")
    assert cache == "/opt/paced5g/solver-cache"
    libs = [f for _b, _d, fs in os.walk(edge.file(cache)) for f in fs if f.endswith(".so")]
    assert libs, "no compiled solver in %s" % cache
    res = run_in(edge, tmp_path, ["/ros_entrypoint.sh", "python3", "-c",
                                  "import casadi, paced5g_control, paced5g_tunnel; print(casadi.__version__)"])
    assert res.returncode == 0, res.stderr
    pins = dict(ln.strip().split("==") for ln in open(os.path.join(m.ROOT, "requirements.txt"))
                if "==" in ln and not ln.startswith("#"))
    assert res.stdout.strip() == pins["casadi"]
    for pkg, exe in (("paced5g_control", "mpc"), ("paced5g_control", "optimizer"),
                     ("paced5g_control", "state_estimator"), ("paced5g_control", "trajectory_generator"),
                     ("paced5g_tunnel", "udp_tunnel")):
        assert os.access(edge.file("/opt/paced5g/install/lib/%s/%s" % (pkg, exe)), os.X_OK), exe
    assert not os.path.exists(edge.file("/opt/paced5g/install/lib/paced5g_sim")), "the edge image carries the simulator"


def test_image_sizes():
    sizes = {t: BUILT[t]["bytes"] for t in images.TARGETS}
    print("image sizes [MB]:", {t: round(b / 1e6) for t, b in sizes.items()})
    assert all(0 < b < SIZE_LIMIT for b in sizes.values()), sizes
    assert sizes["onboard"] < sizes["edge"], "the drone's image carries no solver, casadi or controller"


@pytest.mark.skipif(m.kubectl() is None or shutil.which("ip") is None, reason="needs kubectl and iproute2")
def test_the_six_pods_start_from_the_edge_image_and_fly_scenario1(edge, onboard, tmp_path):
    import cluster
    import netns_flight
    import proofs

    objs = m.render("k8s/overlays/drone1")
    missing = netns_flight.flight_missing(cluster.find_devel(), objs)
    if missing:
        pytest.skip("the closed-loop flight needs: %s" % ", ".join(missing))
    report = {}
    h = images.ImageHarness(objs, {"paced5g-edge": edge, "paced5g-onboard": onboard}, workdir=str(tmp_path),
                            devel=cluster.find_devel(), secrets=cluster.new_tunnel_secret())
    with h:
        try:
            proofs.prove_wiring(h, report)
            report["ready_s_by_pod"] = h.readiness()
            assert set(h.pods) == {"ros-master", "trajectory-generator", "state-estimator", "mpc", "optimizer",
                                   "udp-tunnel"}, report["not_runnable_yet"]
            for pod in h.pods.values():   # each runs in the image, as its user
                pid = pod.proc.pid
                assert os.readlink("/proc/%d/root" % pid).endswith("/rootfs"), pod.name
                assert os.stat("/proc/%d" % pid).st_uid == 10001, pod.name
            netns_flight.fly_scenario1(h, report)
        except Exception:
            print(images.pod_logs(h))
            raise
    summary = {k: report.get(k) for k in ("ready_s", "ready_s_by_pod", "tracking", "estimation_rms_euc",
                                          "command_rate", "delay")}
    print("flight through the image pods:", json.dumps(summary, indent=1))
    out = os.path.join(os.path.dirname(images.IMAGES_JSON), "flight.json")
    with open(out, "w") as f:
        json.dump(summary, f, indent=1)
    assert report["first_command"]["publisher"] == "/udp_tunnel"
    assert report["command_rate"]["edge"]["mean"] > 25.0, report["command_rate"]
    assert report["delay"]["link"]["closed_loop"] > 0.02
    assert report["tracking_rms_euc"] <= netns_flight.TRACKING_RMS_BOUND, report["tracking"]
