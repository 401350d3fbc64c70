"""nodes/cflib_driver on a real roscore with the fake link (``uri: fake://``): the ROS shell
delivers cmd_vel at 30 Hz as setpoints, stops on the failsafe's cut and again on SIGINT.

The fake writes every call it gets to a JSON-lines file; the peer publishing the commands reads
that file to know when the node has acted (no sleeps standing in for it)."""
import json
import os
import signal
import sys

import pytest

from paced5g_sim.mission import procs

pytest.importorskip("rospy")
pytest.importorskip("geometry_msgs.msg")

NODE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "nodes", "cflib_driver")

PEER = r"""
import json, sys, time
import rospy
from geometry_msgs.msg import Twist
from std_msgs.msg import String
record, cut = sys.argv[1], sys.argv[2] == "cut"

def calls():
    try:
        with open(record) as f:
            return [json.loads(l)["call"] for l in f if l.endswith("\n")]
    except FileNotFoundError:
        return []

def wait(cond, what, timeout=30.0):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            sys.exit("timed out waiting for " + what)
        time.sleep(0.01)

rospy.init_node("peer", disable_signals=True)
cmd = rospy.Publisher("cmd_vel", Twist, queue_size=100)
mode = rospy.Publisher("arbiter/mode", String, queue_size=10, latch=True)
wait(lambda: cmd.get_num_connections() > 0 and mode.get_num_connections() > 0, "the node's subscriptions")
wait(lambda: "commander.send_setpoint" in calls(), "the unlock")
mode.publish(String("edge"))
t = Twist()
t.linear.x, t.linear.y, t.linear.z, t.angular.z = 5.0, -3.0, 36000.0, -12.0
rate = rospy.Rate(30)
for _ in range(30):
    cmd.publish(t)
    rate.sleep()
wait(lambda: calls().count("commander.send_setpoint") >= 31, "the 30 setpoints")
if cut:
    mode.publish(String("failsafe:cut"))
    wait(lambda: "commander.send_stop_setpoint" in calls(), "the stop on the cut")
    for _ in range(5):          # the cut phase's zero-thrust cmd_vel: refused
        cmd.publish(Twist())
        rate.sleep()
print("peer done")
"""


def read_calls(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


@pytest.mark.parametrize("cut", [True, False], ids=["cut", "sigint"])
def test_the_node_flies_cmd_vel_and_stops_on_the_cut_or_on_sigint(tmp_path, cut):
    port = procs.free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_IP="127.0.0.1",
               ROS_LOG_DIR=str(tmp_path / "ros"))
    env.pop("ROS_HOSTNAME", None)
    record = str(tmp_path / "calls.jsonl")
    with procs.ProcessGroup(str(tmp_path / "logs")) as pg:
        pg.start("roscore", ["roscore", "-p", str(port)], env)
        procs.wait_for(lambda: _master_up(env), 30, "the master")
        node = pg.start("node", [sys.executable, NODE, "_uri:=fake://bench", "_fake_record:=" + record], env)
        peer = pg.start("peer", [sys.executable, "-c", PEER, record, "cut" if cut else "-"], env, transient=True)
        assert peer.wait(90) == 0, open(pg.log_path("peer")).read()
        n_before = len(read_calls(record))
        node.send_signal(signal.SIGINT)
        assert node.wait(30) == 0, open(pg.log_path("node")).read()
    calls = read_calls(record)
    names = [c["call"] for c in calls]
    assert names[:2] == ["open_link", "commander.send_setpoint"]
    assert calls[0]["args"] == ["fake://bench"] and calls[1]["args"] == [0.0, 0.0, 0.0, 0]
    flown = [c for c in calls[2:] if c["call"] == "commander.send_setpoint"]
    assert len(flown) == 30
    assert all(c["args"] == [-3.0, 5.0, -12.0, 36000] for c in flown)   # roll, cflib pitch (= linear.x), yaw, thrust
    gaps = [b["t"] - a["t"] for a, b in zip(flown, flown[1:])]
    assert sorted(gaps)[len(gaps) // 2] == pytest.approx(1 / 30.0, abs=0.01)   # the sender's 30 Hz, median gap
    stop = names.index("commander.send_stop_setpoint")
    assert "commander.send_setpoint" not in names[stop:]               # nothing after the stop
    assert names.count("commander.send_stop_setpoint") == 1
    # after SIGINT: the cut had stopped the motors already, so only the link is closed; else stop, close
    assert names[n_before:] == (["close_link"] if cut else ["commander.send_stop_setpoint", "close_link"])
    assert "log.add_config" in names


def _master_up(env):
    import xmlrpc.client

    try:
        return xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getPid("/test")[0] == 1
    except OSError:
        return False
