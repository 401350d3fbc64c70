"""The manifests wire up: the rendered pods, run as processes in their own network namespaces,
find the master and each other exactly as configured (tests/deploy/netns_harness.py describes
the harness: cluster.py, proofs.py, netns_flight.py)."""
import errno
import glob
import os
import shutil
import subprocess

import cluster
import manifests as m
import netns_flight
import proofs
import pytest

if m.kubectl() is None:
    pytest.skip("kubectl is not installed (it renders the kustomizations)", allow_module_level=True)
pytest.importorskip("rospy", reason="needs ROS: the pods run the nodes from the devel space")
if os.geteuid() != 0 or shutil.which("ip") is None:
    pytest.skip("needs root and iproute2 (ip netns), as CI has", allow_module_level=True)

OVERLAY = "k8s/overlays/drone1"


def _leftovers(prefix):
    listed = subprocess.run(["ip", "netns", "list"], stdout=subprocess.PIPE, text=True).stdout
    return [ln for ln in listed.splitlines() if ln.startswith(prefix)] + glob.glob("/etc/netns/%s*" % prefix)


@pytest.fixture(scope="module")
def objs():
    return m.render(OVERLAY)


@pytest.fixture(scope="module")
def wired(objs, tmp_path_factory):
    """One bring-up shared by the wiring checks: (harness, report), torn down after the module."""
    h = cluster.Harness(objs, workdir=str(tmp_path_factory.mktemp("pods")), devel=cluster.find_devel(),
                   secrets=cluster.new_tunnel_secret())
    report = {}
    with h:
        proofs.prove_wiring(h, report)
        yield h, report
    assert not _leftovers(h.prefix + "-"), "namespaces or /etc/netns entries left behind"


def test_master_and_trajectory_generator_come_up_by_service_name(wired):
    h, report = wired
    assert "ros-master" in h.pods and "trajectory-generator" in h.pods, report
    uri = report["registered"]["/trajectory_generator"]
    assert uri.startswith("http://%s:" % h.pods["trajectory-generator"].ip)
    env = h.pods["trajectory-generator"].env(h.pods["trajectory-generator"].container)
    assert env["ROS_MASTER_URI"] == "http://ros-master:11311" and env["ROS_IP"] == h.pods["trajectory-generator"].ip


def test_every_pod_that_can_run_is_ready_and_registered_at_its_own_address(wired):
    h, report = wired
    assert set(report["not_runnable_yet"]) | set(h.pods) == {
        "ros-master", "trajectory-generator", "state-estimator", "mpc", "optimizer", "udp-tunnel"}
    graph = h.graph(from_pod=h.pods["trajectory-generator"])  # ask the master from another pod
    for name, pod in h.pods.items():
        assert pod.probe("readinessProbe") == 0, name
        inv = m.pod_invocation(pod.container)
        if inv:
            assert graph["nodes"]["/" + inv[2]].startswith("http://%s:" % pod.ip), (name, graph["nodes"])
    assert len({p.ip for p in h.pods.values()}) == len(h.pods)
    assert "/reference" in graph["publishers"]


def test_a_topic_crosses_pods_over_tcpros(wired):
    h, report = wired
    got = proofs.prove_topic_between_pods(h, report)
    assert got["type"] == "paced5g_msgs/ReferenceHorizon" and got["bytes"] > 1000


def test_liveness_fails_when_the_node_process_is_gone(wired):
    h, _ = wired
    pod = h.pods["trajectory-generator"]
    pod.stop()
    try:
        assert pod.probe("livenessProbe") != 0  # registered at the master, but gone: getPid fails
    finally:
        pod.start()
    h.wait_probe(pod, "readinessProbe")


def test_master_restart_fails_liveness_and_container_restarts_recover(wired):
    h, report = wired
    proofs.prove_master_restart_recovery(h, report)
    graph = h.graph()
    for name in report["restart_recovery"]:
        node = "/" + m.pod_invocation(h.pods[name].container)[2]
        assert graph["nodes"][node].startswith("http://%s:" % h.pods[name].ip)


def test_the_drone_side_reaches_the_edge_only_through_the_link(wired):
    h, _ = wired
    link, drone = h.add_link_and_drone()
    master_ip = h.master_pod().ip
    probe = ("import socket,sys\ns=socket.socket();s.settimeout(3)\n"
             "try:\n s.connect((sys.argv[1],11311));print(0)\nexcept OSError as e:\n print(e.errno)")
    run = lambda ns: subprocess.run(["ip", "netns", "exec", ns, "python3", "-c", probe, master_ip],  # noqa: E731
                                    stdout=subprocess.PIPE, text=True, timeout=20).stdout.strip()
    assert run(drone) == str(errno.ENETUNREACH), "the drone namespace must have no route to the pods"
    assert run(link) == "0", "the link emulator's namespace sits on the pod network"
    ip, port = h.tunnel_endpoint()
    assert (ip, port) == (h.pods["udp-tunnel"].ip, 47000)


def test_cleanup_on_failure(objs, tmp_path):
    h = cluster.Harness(objs, workdir=str(tmp_path), devel=cluster.find_devel(), secrets=cluster.new_tunnel_secret())
    with pytest.raises(RuntimeError, match="boom"):
        with h:
            h.create_pods(only={"ros-master"})
            h.start_pods()
            h.wait_probe(h.master_pod(), "readinessProbe")
            proc = h.master_pod().proc
            assert _leftovers(h.prefix + "-")
            raise RuntimeError("boom")
    assert proc.poll() is not None
    assert not _leftovers(h.prefix + "-")


def test_closed_loop_flies_scenario1_through_the_pods(objs, tmp_path):
    missing = netns_flight.flight_missing(cluster.find_devel(), objs)
    if missing:
        pytest.skip("the closed-loop flight needs what the project does not have yet: %s" % ", ".join(missing))
    report = {}
    with cluster.Harness(objs, workdir=str(tmp_path), devel=cluster.find_devel(), secrets=cluster.new_tunnel_secret()) as h:
        proofs.prove_wiring(h, report)
        netns_flight.fly_scenario1(h, report)
    print("netns flight:", {k: report[k] for k in ("tracking", "estimation_rms_euc", "delay", "command_rate")})
    assert report["first_command"]["publisher"] == "/udp_tunnel"
    assert report["command_rate"]["edge"]["mean"] > 25.0, report["command_rate"]  # the MPC runs at 30 Hz
    assert report["delay"]["link"]["closed_loop"] > 0.02, "the commands went through the emulated link"
    assert report["estimation_rms_euc"] is not None
    assert report["tracking_rms_euc"] <= netns_flight.TRACKING_RMS_BOUND, report["tracking"]
