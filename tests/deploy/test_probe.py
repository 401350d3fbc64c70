"""The pods' probe against a real roscore and a real node started the way a pod starts it
(ros_entrypoint.sh -> paced5g-pod -> rosparam load -> the node), on loopback."""
import os
import shutil
import socket
import subprocess
import sys
import xmlrpc.client

import manifests as m
import pytest
import yaml

from paced5g_sim.mission import procs

pytest.importorskip("rospy", reason="needs ROS (roscore and a rospy node)")
if shutil.which("roscore") is None:
    pytest.skip("roscore is not on PATH", allow_module_level=True)

DOCKER = os.path.join(m.ROOT, "docker")
PROBE = [sys.executable, os.path.join(DOCKER, "paced5g_probe.py")]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _devel():
    """The devel space of the sourced environment (the first CMAKE_PREFIX_PATH entry with our package)."""
    for p in os.environ.get("CMAKE_PREFIX_PATH", "").split(":"):
        if os.path.exists(os.path.join(p, "lib", "paced5g_control", "trajectory_generator")):
            return p
    pytest.skip("no built devel space with paced5g_control on CMAKE_PREFIX_PATH (source scripts/env.sh)")


@pytest.fixture
def ros_env(tmp_path):
    port = _free_port()
    return dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_IP="127.0.0.1",
                ROS_HOME=str(tmp_path / "ros"), PACED5G_OVERLAY=_devel()), port


def _probe(env, *args):
    return subprocess.run(PROBE + list(args), env=env, capture_output=True, timeout=30).returncode


def test_probe_detects_unknown_nodes_and_a_restarted_master(ros_env, tmp_path):
    env, port = ros_env
    running = []
    try:
        assert _probe(env, "master") == 1, "no master yet"
        running.append(procs.start(["roscore", "-p", str(port)], env, str(tmp_path / "master1.log")))
        assert _probe(env, "master", "--wait", "30") == 0
        assert _probe(env, "node", "/trajectory_generator") == 1, "unknown node must fail"
        # The probe's own case: a node that stays lost. With its master_watch on (the default) the
        # node would leave by itself after the restart below (test_recovery.py proves that path).
        xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).setParam("/probe_test", "/master_watch/enabled", False)

        params = os.path.join(m.ROOT, "src/paced5g_control/config/trajectory.yaml")
        node = procs.start([os.path.join(DOCKER, "ros_entrypoint.sh"), os.path.join(DOCKER, "pod_entrypoint.sh"),
                            "--params", params,
                            "paced5g_control", "trajectory_generator"], env, str(tmp_path / "node.log"))
        running.append(node)
        assert procs.wait_until(lambda: _probe(env, "node", "/trajectory_generator", "--publishes", "/reference") == 0,
                                30), open(str(tmp_path / "node.log")).read()
        assert _probe(env, "node", "/trajectory_generator") == 0
        node_uri = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).lookupNode("/probe_test", "/trajectory_generator")[2]
        assert _probe(env, "node", "/trajectory_generator", "--publishes", "/not_published") == 1
        assert _probe(env, "node", "/trajectory_generator", "--serves", "/optimizer/solve") == 1
        assert _probe(dict(env, ROS_IP="10.213.255.1"), "node", "/trajectory_generator") == 1, "another pod's IP"
        # paced5g-pod loaded the node's parameters at the root, as the launch file does
        got = subprocess.run(["rosparam", "get", "/trajectory_generator/extra_points"], env=env,
                             stdout=subprocess.PIPE, text=True, timeout=30).stdout.strip()
        with open(params) as f:
            assert int(got) == yaml.safe_load(f)["trajectory_generator"]["extra_points"]

        procs.stop(running.pop(0))  # the master goes away
        assert _probe(env, "node", "/trajectory_generator") == 1
        running.append(procs.start(["roscore", "-p", str(port)], env, str(tmp_path / "master2.log")))
        assert _probe(env, "master", "--wait", "30") == 0
        assert node.poll() is None, "the node process is still running..."
        assert _probe(env, "node", "/trajectory_generator") == 1, "...but a restarted master does not know it"
        # The node touches the new master once (one topic, under its own name): known, but half lost.
        master = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])
        code, _, _ = master.registerPublisher("/trajectory_generator", "/reference", "paced5g_msgs/ReferenceHorizon",
                                              node_uri)
        assert code == 1 and master.lookupNode("/probe_test", "/trajectory_generator")[0] == 1
        assert _probe(env, "node", "/trajectory_generator") == 1, "/rosout is not registered at the new master"
    finally:
        for p in running:
            procs.stop(p)


def test_pod_entrypoint_fails_clearly_for_an_unknown_executable(ros_env, tmp_path):
    env, _ = ros_env
    res = subprocess.run([os.path.join(DOCKER, "ros_entrypoint.sh"), os.path.join(DOCKER, "pod_entrypoint.sh"),
                          "paced5g_control", "no_such_node"], env=env, capture_output=True,
                         text=True, timeout=30)
    assert res.returncode == 127 and "no lib/paced5g_control/no_such_node" in res.stderr
