"""nodes/fault_injector on a real roscore: it copies a genuine message, waits for every
subscriber and delivers its whole burst to them."""
import json
import os
import subprocess
import sys

import pytest

from paced5g_sim.mission import procs

pytest.importorskip("rospy")
pytest.importorskip("nav_msgs.msg")

NODE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "nodes", "fault_injector")

# A genuine odometry source at 100 Hz that also listens: it writes down what others publish.
PEER = r"""
import json, sys, time
import rospy
from nav_msgs.msg import Odometry
out = sys.argv[1]
rospy.init_node("peer", disable_signals=True)
seen = []
rospy.Subscriber("uav/odometry", Odometry, lambda m: seen.append(
    (m._connection_header["callerid"], m.header.stamp.to_sec(), m.pose.pose.position.x)), queue_size=100)
pub = rospy.Publisher("uav/odometry", Odometry, queue_size=10)
end = time.time() + float(sys.argv[2])
while time.time() < end:
    m = Odometry()
    m.header.stamp = rospy.Time.now()
    m.pose.pose.position.x = 0.5
    pub.publish(m)
    time.sleep(0.01)
with open(out, "w") as f:
    json.dump([s for s in seen if s[0] != "/peer"], f)
"""


def test_a_burst_of_far_odometry_reaches_the_subscriber(tmp_path):
    port = procs.free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_IP="127.0.0.1",
               ROS_LOG_DIR=str(tmp_path / "ros"))
    env.pop("ROS_HOSTNAME", None)
    with procs.ProcessGroup(str(tmp_path / "logs")) as pg:
        pg.start("roscore", ["roscore", "-p", str(port)], env)
        out = tmp_path / "seen.json"
        peer = pg.start("peer", [sys.executable, "-c", PEER, str(out), "8"], env)
        inj = subprocess.run([sys.executable, NODE, "far_odometry", "--timeout", "8"], env=env,
                             capture_output=True, text=True, timeout=60)
        assert inj.returncode == 0, inj.stderr
        report = json.loads(inj.stdout.strip().splitlines()[-1])
        assert report["count"] == 40 and report["subscribers"] == ["/peer"]
        peer.wait(30)
    seen = json.loads(out.read_text())
    assert len(seen) == 40 and all(x == 1e6 for _, _, x in seen)
    assert all(c.startswith("/fault_injector") for c, _, _ in seen)
    stamps = [t for _, t, _ in seen]
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] == pytest.approx(0.39, abs=0.15)   # 100 Hz
    assert abs(stamps[0] - report["first_stamp"]) < 1e-6


def test_no_template_is_a_clear_exit(tmp_path):
    port = procs.free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_IP="127.0.0.1",
               ROS_LOG_DIR=str(tmp_path / "ros"))
    with procs.ProcessGroup(str(tmp_path / "logs")) as pg:
        pg.start("roscore", ["roscore", "-p", str(port)], env)
        inj = subprocess.run([sys.executable, NODE, "future_reference", "--timeout", "1"], env=env,
                             capture_output=True, text=True, timeout=60)
    assert inj.returncode == 2 and "no paced5g_msgs/ReferenceHorizon on /reference" in inj.stderr
