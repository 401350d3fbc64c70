"""The edge recovers its own processes: respawn under roslaunch and a restarted master, with a
real roscore on a free port and real roslaunch (recovery.launch: the real trajectory_generator
and state_estimator), on loopback. The shipped launch files' respawn settings are read with
roslaunch's own parser. Every process is started and stopped here (the mission's process
helper); only processes that descend from ours are ever signalled."""
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client

import manifests as m
import pytest

from paced5g_sim.mission import procs

pytest.importorskip("rospy", reason="needs ROS (roscore, roslaunch, rospy nodes)")
if shutil.which("roscore") is None or shutil.which("roslaunch") is None:
    pytest.skip("roscore/roslaunch are not on PATH", allow_module_level=True)

from paced5g_msgs.master_watch import EXIT_CODE  # noqa: E402 - after the skip: needs the built workspace

HERE = os.path.dirname(os.path.abspath(__file__))
PROBE = [sys.executable, os.path.join(m.ROOT, "docker", "paced5g_probe.py")]
NODES = ("trajectory_generator", "state_estimator")
OUTPUTS = {"trajectory_generator": ["--publishes", "/reference"], "state_estimator": []}
START_S = 60.0       # a node up under roslaunch, from nothing (loaded CI machine)
REREGISTER_S = 20.0  # after the new master answers: watch (0.5 s) + grace + respawn_delay + start; measured ~2-3 s


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Edge:
    """roscore + roslaunch recovery.launch in one ProcessGroup; what the master knows of the nodes."""

    def __init__(self, tmp_path):
        self.port = _free_port()
        self.uri = "http://127.0.0.1:%d" % self.port
        self.env = dict(os.environ, ROS_MASTER_URI=self.uri, ROS_IP="127.0.0.1", ROS_HOME=str(tmp_path / "ros"),
                        ROS_LOG_DIR=str(tmp_path / "log"), PYTHONUNBUFFERED="1")
        self.env.pop("ROS_HOSTNAME", None)
        self.pg = procs.ProcessGroup(str(tmp_path / "logs"))

    def call(self, uri, method, *args):
        """The value of one XML-RPC call, or None (no answer, code != 1)."""
        try:
            code, _, value = getattr(xmlrpc.client.ServerProxy(uri), method)("/test_recovery", *args)
        except OSError:
            return None
        return value if code == 1 else None

    def start_master(self):
        self.pg.start("roscore", ["roscore", "-p", str(self.port)], self.env)
        procs.wait_for(lambda: self.master_pid() is not None, 30, "roscore on port %d" % self.port)

    def master_pid(self):
        """The rosmaster pid, only if the master answering at our port is the one our roscore started."""
        pids = self.pg.node_pids("roscore", "rosmaster") if self._alive("roscore") else []
        pid = self.call(self.uri, "getPid")
        return pid if pid in pids else None

    def _alive(self, name):
        try:
            return self.pg.proc(name).poll() is None
        except KeyError:
            return False

    def node(self, name):
        """(uri, pid) the master has for /name and the node confirms, else (None, None)."""
        uri = self.call(self.uri, "lookupNode", "/" + name)
        pid = self.call(uri, "getPid") if uri else None
        return (uri, pid) if pid else (None, None)

    def launch_pid(self, name):
        """The pid of node ``name`` among roslaunch's descendants (never anyone else's process)."""
        pids = self.pg.node_pids("roslaunch", name)
        assert len(pids) == 1, pids
        return pids[0]

    def probe(self, name, *args):
        return subprocess.run(PROBE + ["node", "/" + name] + list(args), env=dict(self.env),
                              capture_output=True, timeout=30).returncode

    def healthy(self, name):
        """The node is registered with every topic it has, at a URI that answers (paced5g-probe)."""
        return self.probe(name, *OUTPUTS[name]) == 0

    def params(self):
        return self.call(self.uri, "getParam", "/") or {}

    def log(self):
        """What roslaunch and its nodes (output="screen") have written so far."""
        with open(self.pg.log_path("roslaunch"), errors="replace") as f:
            return f.read()


@pytest.fixture
def edge(tmp_path):
    e = Edge(tmp_path)
    with e.pg:
        e.start_master()
        e.pg.start("roslaunch", ["roslaunch", os.path.join(HERE, "recovery.launch")], e.env)
        procs.wait_for(lambda: all(e.healthy(n) for n in NODES), START_S, "both nodes registered and publishing")
        yield e


def _leaves(tree, prefix=""):
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict) and v:
            out.update(_leaves(v, "%s/%s" % (prefix, k)))
        else:
            out["%s/%s" % (prefix, k)] = v
    return out


def test_a_node_killed_with_sigkill_is_respawned_and_registers_again(edge):
    uri, pid = edge.node("trajectory_generator")
    assert edge.launch_pid("trajectory_generator") == pid
    os.kill(pid, signal.SIGKILL)
    assert procs.wait_until(lambda: edge.node("trajectory_generator")[0] not in (None, uri), START_S), \
        "not respawned: " + edge.log()[-2000:]
    assert procs.wait_until(lambda: edge.healthy("trajectory_generator"), START_S)
    new_uri, new_pid = edge.node("trajectory_generator")
    assert new_pid != pid and new_pid == edge.launch_pid("trajectory_generator")
    assert edge.node("state_estimator")[1] is not None, "the other node is untouched"
    assert edge.pg.proc("roslaunch").poll() is None


def test_a_restarted_master_gets_every_node_and_parameter_back_and_roslaunch_survives(edge):
    before = {n: edge.node(n) for n in NODES}
    params = _leaves(edge.params())
    assert params["/trajectory_generator/shape"] == "hover"   # set only by the launch file
    old_master = edge.master_pid()
    os.kill(old_master, signal.SIGKILL)
    assert edge.pg.proc("roscore").wait(timeout=30) is not None  # roscore ends with its master
    # while no master answers, the nodes notice, wait, and carry on; so does roslaunch
    procs.wait_for(lambda: all("master_watch /%s: the master does not answer" % n in edge.log() for n in NODES),
                   30, "both watches noticing the master is gone")
    assert edge.pg.proc("roslaunch").poll() is None
    assert all(procs.alive(before[n][1]) for n in NODES)

    edge.pg.restart("roscore")  # what a supervisor does: roscore -p PORT, same environment
    procs.wait_for(lambda: edge.master_pid() is not None, 30, "the new master")
    t_master = time.monotonic()
    assert edge.master_pid() != old_master
    back = procs.wait_until(lambda: all(edge.node(n)[0] not in (None, before[n][0]) for n in NODES), REREGISTER_S)
    took = time.monotonic() - t_master
    assert back, "not re-registered %.0f s after the new master: %s" % (
        REREGISTER_S, edge.log()[-3000:])
    assert procs.wait_until(lambda: all(edge.healthy(n) for n in NODES), REREGISTER_S)
    print("re-registered %.2f s after the new master answered" % took)

    for n in NODES:  # each left through its master_watch (EXIT_CODE) and was respawned by roslaunch
        assert edge.node(n)[1] not in (None, before[n][1]) and not procs.alive(before[n][1])
    log = edge.log()
    for n in NODES:
        assert re.search(r"process has died \[pid %d, exit code %d" % (before[n][1], EXIT_CODE), log), n
    assert edge.pg.proc("roslaunch").poll() is None, "roslaunch survives a master it did not start"

    now = _leaves(edge.params())
    lost = {k: v for k, v in params.items() if k != "/run_id" and now.get(k) != v}
    assert not lost, "parameters not restored: %s" % sorted(lost)
    assert now["/run_id"] != params["/run_id"], "the new master keeps its own run_id"

    # and respawn still works under the new master (roslaunch's process monitor needs no master)
    uri, pid = edge.node("state_estimator")
    os.kill(pid, signal.SIGKILL)
    assert procs.wait_until(lambda: edge.node("state_estimator")[0] not in (None, uri) and edge.healthy(
        "state_estimator"), START_S)


def test_the_shipped_edge_launch_respawns_every_node_and_requires_none():
    roslaunch_config = pytest.importorskip("roslaunch.config")
    edge = roslaunch_config.load_config_default([os.path.join(m.ROOT, "src/paced5g_control/launch/edge.launch")], None)
    nodes = {n.name: n for n in edge.nodes}
    assert set(nodes) == {"trajectory_generator", "state_estimator", "optimizer", "mpc", "udp_tunnel"}
    for n in nodes.values():
        assert n.respawn and 0.0 < n.respawn_delay <= 1.0 and not n.required, n.name
    assert not [k for k in edge.params if "master_watch" in k], "the edge keeps the watch on (the default)"
    onboard = roslaunch_config.load_config_default([os.path.join(m.ROOT, "src/paced5g_sim/launch/onboard.launch")],
                                                   None)
    (tunnel,) = [n for n in onboard.nodes if n.name == "udp_tunnel"]
    assert tunnel.required and not tunnel.respawn
    assert onboard.params["/master_watch/enabled"].value is False, "onboard the failsafe must not leave"
