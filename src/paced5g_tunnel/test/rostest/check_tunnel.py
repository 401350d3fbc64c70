#!/usr/bin/env python3
"""rostest: the edge and onboard endpoints under TWO masters, joined only by UDP on loopback.

rostest's master is the edge graph; this node lives there. It starts a second master (a
roscore on a free port) for the onboard graph, the two endpoints with tunnel.launch (a fresh
key in a temporary file, a free UDP port), and onboard_probe.py on the onboard graph, which
publishes odometry and reports the cmd_vel / cmd_stamped it sees as JSON lines. Every process
started here is stopped here.
"""
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import rosgraph
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry

from paced5g_msgs import crazyflie_cmd
from paced5g_msgs.msg import ControlStamped, TunnelStats
from paced5g_msgs.ros_diagnostics import status_values
from paced5g_tunnel import keyfile

PKG = "paced5g_tunnel"
HERE = os.path.dirname(os.path.abspath(__file__))
RATE = 100.0          # odometry rate of the probe [Hz]
CMD_RATE = 30.0       # command rate [Hz]


def free_port(kind):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def wait_for(pred, timeout):
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


class Proc:
    """A child process in its own process group, stopped with SIGINT then SIGKILL."""

    def __init__(self, cmd, env, capture=False):
        self.cmd = cmd
        self.p = subprocess.Popen(cmd, env=env, start_new_session=True, stdin=subprocess.DEVNULL,
                                  stdout=subprocess.PIPE if capture else None,
                                  stderr=subprocess.STDOUT if capture else None, text=capture)

    def stop(self):
        if self.p.poll() is None:
            os.killpg(self.p.pid, signal.SIGINT)
            try:
                self.p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(5)


class Recorder:
    def __init__(self):
        self.items = []
        self.lock = threading.Lock()

    def __call__(self, m):
        with self.lock:
            self.items.append((time.time(), m))

    def since(self, t0):
        with self.lock:
            return [(t, m) for t, m in self.items if t >= t0]


class TunnelTwoGraphs(unittest.TestCase):
    procs = []

    @classmethod
    def setUpClass(cls):
        rospy.init_node("check_tunnel")
        cls.tmp = tempfile.mkdtemp(prefix="p5tunnel-")
        # a class cleanup runs even when this set-up fails half-way (tearDownClass does not: a
        # failed start left the onboard roscore running and the key file behind)
        cls.addClassCleanup(cls._clean_up)
        cls.key_file = os.path.join(cls.tmp, "tunnel.key")
        keyfile.write_key_file(cls.key_file)
        edge_port = free_port(socket.SOCK_DGRAM)
        master_port = free_port(socket.SOCK_STREAM)
        onboard_uri = "http://127.0.0.1:%d" % master_port
        env_o = dict(os.environ, ROS_MASTER_URI=onboard_uri)
        env_o.pop("PACED5G_TUNNEL_KEY", None)
        cls.start(["roscore", "-p", str(master_port)], env_o)
        master = rosgraph.Master("/check_tunnel", master_uri=onboard_uri)
        assert wait_for(lambda: cls._master_up(master), 30.0), "onboard master did not come up"
        launch = ["roslaunch", "--no-summary", PKG, "tunnel.launch", "required:=true", "key_file:=" + cls.key_file]
        cls.start(launch + ["role:=edge", "listen:=127.0.0.1:%d" % edge_port], dict(os.environ))
        cls.start(launch + ["role:=onboard", "listen:=127.0.0.1:0", "peer:=127.0.0.1:%d" % edge_port], env_o)
        cls.probe = cls.start([sys.executable, os.path.join(HERE, "onboard_probe.py"), "_rate:=%g" % RATE],
                              env_o, capture=True)
        cls.onboard_events = []
        cls.events_lock = threading.Lock()
        threading.Thread(target=cls._read_probe, daemon=True).start()
        cls.odom = Recorder()
        cls.obstacle = Recorder()
        cls.cmd_old = Recorder()
        cls.stats = Recorder()
        cls.diagnostics = Recorder()
        rospy.Subscriber("uav/odometry", Odometry, cls.odom, tcp_nodelay=True)
        rospy.Subscriber("obstacle/odometry", Odometry, cls.obstacle, tcp_nodelay=True)
        rospy.Subscriber("cmd_old", ControlStamped, cls.cmd_old, tcp_nodelay=True)
        rospy.Subscriber("tunnel/stats", TunnelStats, cls.stats)
        rospy.Subscriber("diagnostics", DiagnosticArray, cls.diagnostics)
        cls.cmd_pub = rospy.Publisher("cmd_stamped", ControlStamped, queue_size=10)
        ok = wait_for(lambda: len(cls.odom.items) > 20 and any(m.peer for _, m in cls.stats.items), 60.0)
        assert ok, "no odometry through the tunnel within 60 s"

    @classmethod
    def start(cls, cmd, env, capture=False):
        p = Proc(cmd, env, capture)
        cls.procs.append(p)
        return p

    @staticmethod
    def _master_up(master):
        try:
            master.getPid()
            return True
        except Exception:
            return False

    @classmethod
    def _read_probe(cls):
        for line in cls.probe.p.stdout:
            try:
                ev = json.loads(line)
            except ValueError:
                continue
            ev["wall"] = time.time()
            with cls.events_lock:
                cls.onboard_events.append(ev)

    @classmethod
    def events(cls, topic, t0=0.0):
        with cls.events_lock:
            return [e for e in cls.onboard_events if e["topic"] == topic and e["wall"] >= t0]

    @classmethod
    def _clean_up(cls):
        for p in reversed(cls.procs):
            p.stop()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    # ------------------------------------------------------------------ tests, in order
    def test_1_odometry_arrives_at_the_published_rate_and_unlock_runs(self):
        t0 = time.time()
        time.sleep(3.0)   # a measurement window, not a synchronisation
        got = [m for _, m in self.odom.since(t0 + 0.5)]
        marks = self.events("published", t0 + 0.5)        # the probe's publish counter on the other graph
        first, last = marks[0], marks[-1]
        published_rate = (last["n"] - first["n"]) / (last["wall"] - first["wall"])
        received = [t for t, _ in self.odom.items if first["wall"] <= t < last["wall"]]
        received_rate = len(received) / (last["wall"] - first["wall"])
        self.assertAlmostEqual(published_rate, RATE, delta=0.1 * RATE)     # the probe kept its rate
        self.assertAlmostEqual(received_rate, published_rate, delta=0.03 * published_rate)
        stamps = [m.header.stamp.to_sec() for m in got]
        self.assertTrue(all(b > a for a, b in zip(stamps, stamps[1:])), "out of order")
        self.assertTrue(all(m.header.frame_id == "world" and m.child_frame_id == "uav"
                            and m.pose.pose.position.z == 1.0 for m in got))
        obstacle = [t for t, _ in self.obstacle.items if first["wall"] <= t < last["wall"]]
        self.assertAlmostEqual(len(obstacle) / (last["wall"] - first["wall"]), published_rate,
                               delta=0.03 * published_rate)
        # no command yet: the onboard endpoint releases the thrust lock with zero-thrust setpoints
        unlock = self.events("cmd_vel", t0 + 0.5)
        self.assertAlmostEqual(len(unlock) / 2.5, 10.0, delta=1.5)
        self.assertTrue(all(e["x"] == e["y"] == e["z"] == e["az"] == 0.0 for e in unlock))
        # the endpoint's own count: its rate is over the last stats period, and the messages it
        # counted between two stats are the ones that reached this graph then
        (ta, a), (tb, stats) = self.stats.since(t0)[-2:]
        na, nb = [[t for t in m.topics if t.topic == "uav/odometry"][0] for m in (a, stats)]
        counted = nb.messages - na.messages
        self.assertAlmostEqual(nb.rate, counted / (stats.header.stamp - a.header.stamp).to_sec(), delta=0.02 * nb.rate)
        arrived = len([t for t, _ in self.odom.items if ta <= t < tb])
        self.assertLessEqual(abs(arrived - counted), 0.1 * counted + 5)
        self.assertAlmostEqual(nb.rate, RATE, delta=0.1 * RATE)
        # link-level drops: at most the few datagrams that arrived before the handshake finished
        # (wire format v2: data of a traffic session the edge has not paired yet, handshake records
        # that crossed)
        drops = dict(zip(stats.drop_reasons, stats.drop_counts))
        self.assertLessEqual(set(drops), {"unknown_session", "unpaired_control"}, drops)
        self.assertLess(sum(drops.values()), 20, drops)
        self.assertTrue(stats.peer.startswith("127.0.0.1:"))
        # the same counters as a diagnostic_msgs status (diagnostic_aggregator's input), OK while paired
        tunnel = [st for _, arr in self.diagnostics.since(t0) for st in arr.status if st.name == "udp_tunnel_edge"]
        self.assertGreaterEqual(len(tunnel), 2)
        last = tunnel[-1]
        self.assertEqual(last.level, DiagnosticStatus.OK, last.message)
        values = status_values(last)
        self.assertGreater(values["uav/odometry.messages"], nb.messages - 2 * RATE)
        self.assertAlmostEqual(values["uav/odometry.rate"], RATE, delta=0.1 * RATE)
        self.assertLess(values["peer_last_seen"], 1.0)

    def test_2_commands_come_back_as_cmd_old_and_become_cmd_vel(self):
        t0 = time.time()
        sent = {}
        r = rospy.Rate(CMD_RATE)
        for k in range(1, 61):
            m = ControlStamped()
            m.header.stamp = rospy.Time.now()
            m.header.frame_id = "world"
            m.seq = k
            m.thrust = 0.2649 + 0.001 * (k % 5)
            m.roll = 0.05 * math.sin(k)
            m.pitch = -0.1 + 0.01 * (k % 3)
            m.yaw_rate = 0.0
            m.duration = 1.0 / CMD_RATE
            self.cmd_pub.publish(m)
            sent[k] = m
            r.sleep()
        self.__class__.last_command = sent[60]
        self.assertTrue(wait_for(lambda: len(self.cmd_old.since(t0)) >= 60, 5.0))
        back = {m.seq: m for _, m in self.cmd_old.since(t0)}
        self.assertEqual(set(back), set(sent))
        for k, m in sent.items():
            self.assertEqual(back[k].header.stamp, m.header.stamp)          # the stamp, unchanged to the ns
            self.assertEqual((back[k].thrust, back[k].roll, back[k].pitch), (m.thrust, m.roll, m.pitch))
        delays = [(t - back[m.seq].header.stamp.to_sec()) for t, m in self.cmd_old.since(t0)]
        self.assertLess(sorted(delays)[len(delays) // 2], 0.02)            # loop-back median on loopback
        # cmd_vel: the Crazyflie convention (crazyflie_cmd), one per command, in order
        self.assertTrue(wait_for(lambda: len(self.events("cmd_stamped", t0)) >= 60, 5.0))
        cmds = self.events("cmd_stamped", t0)
        self.assertEqual([e["seq"] for e in cmds], list(range(1, 61)))
        self.assertTrue(all(e["stamp"] == sent[e["seq"]].header.stamp.to_nsec() for e in cmds))
        expected = [crazyflie_cmd.command_to_twist_fields(m.thrust, m.roll, m.pitch, m.yaw_rate)
                    for m in sent.values()]
        vel = [e for e in self.events("cmd_vel", t0) if e["z"] > 0]
        for want in expected:
            self.assertTrue(any(abs(e["x"] - want["linear_x"]) < 1e-9 and abs(e["y"] - want["linear_y"]) < 1e-9
                                and abs(e["z"] - want["linear_z"]) < 1e-6 for e in vel), want)

    def test_3_link_silence_hands_cmd_vel_to_the_failsafe(self):
        last = self.last_command
        t_quiet = time.time()
        self.assertTrue(wait_for(lambda: len(self.events("cmd_vel", t_quiet + 0.5)) >= 50, 5.0))
        fs = [e for e in self.events("cmd_vel", t_quiet + 0.5)][:50]
        span = fs[-1]["wall"] - fs[0]["wall"]
        self.assertAlmostEqual(49 / span, 50.0, delta=6.0)                  # the failsafe's 50 Hz
        vertical = last.thrust * math.cos(last.roll) * math.cos(last.pitch)
        for e in fs:   # holding the (fixed) odometry position: level, about the commanded hover thrust
            self.assertLess(abs(e["x"]) + abs(e["y"]), 0.5)
            self.assertAlmostEqual(e["z"], crazyflie_cmd.thrust_to_pwm(vertical), delta=0.02 * e["z"])

    def test_4_an_endpoint_without_key_refuses_to_start(self):
        port = free_port(socket.SOCK_STREAM)
        env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
        env.pop("PACED5G_TUNNEL_KEY", None)
        p = self.start(["roslaunch", "--no-summary", "-p", str(port), PKG, "tunnel.launch", "role:=edge",
                        "listen:=127.0.0.1:0", "required:=true", "output:=screen"], env, capture=True)
        out, _ = p.p.communicate(timeout=60)
        self.assertIn("cannot start: no key", out)
        self.assertIn("insecure", out)


if __name__ == "__main__":
    rostest.rosrun(PKG, "tunnel_two_graphs", TunnelTwoGraphs, sys.argv)
