#!/usr/bin/env python3
"""rostest: the whole loop flies over the emulated 5G link, and the bags say how well.

rostest's master is the edge graph's; this node starts the rest of a run (onboard master,
onboard launch, link emulator, edge launch, recorders) through paced5g_sim.mission.run, once per
entry of ~runs, and then checks the recorded bags with the report's metric functions. The
bounds are parameters of the .test file, so they are visible where the test is declared.
"""
import os
import shutil
import sys
import tempfile
import threading
import unittest

import rospy
import rostest

from paced5g_msgs.msg import ControlStamped, DelayEstimate
from paced5g_sim import mission
from paced5g_sim.report import metrics as report
from paced5g_tunnel.keyfile import write_key_file


class Recorder:
    """Edge-side arrival times of cmd_stamped and the last delay estimate, live."""

    def __init__(self):
        self.lock = threading.Lock()
        self.cmd_times = []
        self.delay = None
        self.recording = False
        rospy.Subscriber("cmd_stamped", ControlStamped, self._cmd, queue_size=100, tcp_nodelay=True)
        rospy.Subscriber("delay", DelayEstimate, self._delay, queue_size=10, tcp_nodelay=True)

    def _cmd(self, msg):
        if self.recording:
            with self.lock:
                self.cmd_times.append(rospy.get_time())

    def _delay(self, msg):
        self.delay = msg

    def rate(self):
        with self.lock:
            t = list(self.cmd_times)
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 2 else 0.0


class MissionTest(unittest.TestCase):
    runs = {}
    rec = None

    @classmethod
    def setUpClass(cls):
        cls.p = rospy.get_param("~")
        cls.out = tempfile.mkdtemp(prefix="paced5g_mission_")
        key = os.path.join(cls.out, "tunnel.key")
        write_key_file(key)
        cls.rec = Recorder()
        hold = float(cls.p.get("hold", 4.0))
        for spec_d in cls.p["runs"]:
            spec = mission.RunSpec(**dict(dict(hold=hold), **spec_d))
            lap = mission.lap_time(spec.shape)  # the shipped trajectory's, e.g. fast circle 1 m at 0.5 m/s
            spec.duration = spec.duration or spec.flight_time() + 1.0   # hold + the lap + 2 s, and 1 s more
            d = os.path.join(cls.out, spec.name)
            record = bool(spec_d.get("compensation", True))
            cls.rec.recording = False

            def live(record=record):
                cls.rec.recording = record

            mission.run(spec, d, key, log=rospy.loginfo, edge_master=os.environ["ROS_MASTER_URI"], on_live=live)
            cls.rec.recording = False
            run = report.load_run(d)
            start = run.hold_end() + 2.0
            cls.runs[spec.name] = (run, (start, start + lap), spec)

    @classmethod
    def tearDownClass(cls):
        if cls.p.get("keep_bags", False):
            rospy.loginfo("bags kept in %s", cls.out)
        else:
            shutil.rmtree(cls.out, ignore_errors=True)

    def _run(self, compensation, scenario="scenario1"):
        for run, window, spec in self.runs.values():
            if spec.compensation == compensation and spec.scenario == scenario:
                return run, window, spec
        self.skipTest("no %s run with compensation %s" % (scenario, compensation))

    def test_tracking_with_estimator(self):
        run, window, _ = self._run(True)
        rms = report.tracking_rms(run, window)
        rospy.loginfo("tracking RMS with estimator: %s", rms)
        self.assertLessEqual(rms["euc"], float(self.p["max_rms_estimator"]))

    def test_no_height_offset_with_the_observer(self):
        """The simulator's airframe is heavier than the model (mismatch preset): without the
        disturbance observer the mean height error is several cm; with it, none."""
        run, window, spec = self._run(True)
        if not spec.disturbance:
            self.skipTest("observer off in this run")
        rms = report.tracking_rms(run, window)
        d = report.disturbance_summary(run, window)
        rospy.loginfo("mean height error %.2f cm (%s preset); observer d %s", 100 * rms["mean_z"], run.mismatch, d)
        self.assertEqual(run.mismatch, spec.mismatch or run.mismatch)
        self.assertIsNotNone(d, "no disturbance estimate in the bags")
        self.assertLessEqual(abs(rms["mean_z"]), float(self.p["max_mean_height_error"]))

    def test_without_estimator_is_worse(self):
        with_est = report.tracking_rms(self._run(True)[0], self._run(True)[1])["euc"]
        run, window, _ = self._run(False)
        without = report.tracking_rms(run, window)["euc"]
        rospy.loginfo("tracking RMS without estimator: %.4f m (with: %.4f m)", without, with_est)
        self.assertGreaterEqual(without, float(self.p["min_ratio_without"]) * with_est)

    def test_tau_hat_matches_link(self):
        """tau_hat against the true closed loop: the emulator's down + up mean delay plus the
        edge's own share (command stamp, taken before the solve, to the command on the edge
        graph: the paper's d3), measured independently of the estimator from the edge bag."""
        run, window, _ = self._run(True)
        d = report.delay_summary(run, window)
        self.assertIn("closed_loop_truth", d, "link emulator's true mean or the edge bag's commands missing")
        rospy.loginfo("tau_hat %.1f ms; true closed loop %.1f ms = link %.1f ms + edge share %.1f ms",
                      1e3 * d["tau_hat_final"], 1e3 * d["closed_loop_truth"], 1e3 * d["link"]["closed_loop"],
                      1e3 * d["edge_share"])
        self.assertAlmostEqual(d["tau_hat_final"], d["closed_loop_truth"],
                               delta=float(self.p["tau_tolerance"]) * d["closed_loop_truth"])

    def test_throws_avoided(self):
        run, _, _ = self._run(True, "scenario2")
        d_min, per = report.obstacle_min_distance(run)
        rospy.loginfo("throws: %s", per)
        self.assertEqual(len(per), int(self.p.get("throws", 2)))
        r_d = run.radii[1]  # the NMPC's obstacle radius, as the mission recorded it (optimizer.yaml)
        self.assertIsNotNone(r_d)
        for th in per:
            self.assertIsNotNone(th["min_distance"])
            self.assertGreater(th["min_distance"], r_d)
        # each ball of each throw (a pair is one throw with two balls), by the ground truth's per-ball arrays
        balls = report.throw_balls(run)
        rospy.loginfo("per ball: %s", [[(b["id"], b["min_distance"], b["prediction"]) for b in bs] for bs in balls])
        if "balls" in self.p:      # balls per throw, "1,1,2"
            self.assertEqual([len(bs) for bs in balls], [int(n) for n in str(self.p["balls"]).split(",")])
        for bs in balls:
            for b in bs:
                self.assertGreater(b["min_distance"], r_d, "ball %d came within r_d" % b["id"])
                pr = b["prediction"]
                if pr is not None and "max_active_error" in self.p:   # no active obstacle published far off
                    self.assertLessEqual(pr["active_max"] or 0.0, float(self.p["max_active_error"]))

    def test_back_on_reference_after_each_throw(self):
        run, _, _ = self._run(True, "scenario2")
        rec = report.recovery_time(run, tol=float(self.p["recovery_tol"]))
        rospy.loginfo("recovery times after the throws: %s s", rec)
        self.assertEqual(len(rec), int(self.p.get("throws", 2)))
        for r in rec:
            self.assertIsNotNone(r, "did not get back within %s m" % self.p["recovery_tol"])
            self.assertLessEqual(r, float(self.p["max_recovery"]))

    def test_command_rate(self):
        rate = self.rec.rate()
        rospy.loginfo("cmd_stamped rate at the edge: %.2f Hz over %d commands", rate, len(self.rec.cmd_times))
        self.assertAlmostEqual(rate, 30.0, delta=float(self.p.get("rate_tolerance", 2.0)))


if __name__ == "__main__":
    rospy.init_node("check_mission")
    rostest.rosrun("paced5g_sim", "check_mission", MissionTest, sys.argv)
