#!/usr/bin/env python3
"""rostest: one row of the fault benchmark flies, and its targets hold.

rostest's master is the edge graph's; this node flies the row named by ~fault through
paced5g_sim.mission.faults.fly (the onboard graph, the link emulator with its fault control
channel, the edge launch, the recorders, the fault at ~fault_at seconds after the loop went live)
and judges it with paced5g_sim.mission.fault_eval, exactly as bench/bench_faults.py does. The
bounds are parameters of the .test file (fault_eval.Bounds' names), so they are visible where the
test is declared; a target the row does not have (recovery for a link fault, say) is skipped.
"""
import dataclasses
import os
import shutil
import sys
import tempfile
import unittest

import rospy
import rostest

from paced5g_sim.mission import fault_eval, faults
from paced5g_tunnel.keyfile import write_key_file


class FaultTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.p = rospy.get_param("~")
        r = faults.row(cls.p["fault"])
        cls.out = tempfile.mkdtemp(prefix="paced5g_fault_")
        key_file = os.path.join(cls.out, "tunnel.key")
        write_key_file(key_file)
        fault_at, after = float(cls.p.get("fault_at", faults.FAULT_AT)), float(cls.p.get("after", faults.AFTER))
        hold = float(cls.p.get("hold", faults.HOLD))
        run_dir = os.path.join(cls.out, r.name)
        meta = faults.fly(r, run_dir, key_file, log=rospy.loginfo, edge_master=os.environ["ROS_MASTER_URI"], hold=hold,
                          fault_at=fault_at, after=after)
        bounds = fault_eval.Bounds(**{f.name: float(cls.p[f.name]) for f in dataclasses.fields(fault_eval.Bounds)
                                      if f.name in cls.p})
        cls.metrics = fault_eval.evaluate(fault_eval.load(run_dir), meta["live_wall_time"] + hold,
                                          faults.fault_wall_time(meta, fault_at), meta["end_wall_time"],
                                          faults.duration(r), bounds)
        cls.targets = {key: (name, value, met)
                       for key, name, value, met in fault_eval.targets(faults.judged_as(r), cls.metrics, bounds)}
        rospy.loginfo("fault %s: %s", r.name, {k: v for k, v in cls.metrics.items() if not k.startswith("t_")})
        for name, value, met in cls.targets.values():
            rospy.loginfo("fault %s: %s: %s -> %s", r.name, name, value, "met" if met else "MISSED")

    @classmethod
    def tearDownClass(cls):
        if cls.p.get("keep_bags", False):
            rospy.loginfo("bags kept in %s", cls.out)
        else:
            shutil.rmtree(cls.out, ignore_errors=True)

    def _target(self, *keys):
        for key in keys:
            if key in self.targets:
                name, value, met = self.targets[key]
                self.assertTrue(met, "%s: measured %s" % (name, value))
                return
        self.skipTest("no %s target for this fault" % " or ".join(keys))

    def test_no_floor_contact_or_a_landing_near_the_hold_point(self):
        self._target("floor", "landing")

    def test_deviation_bounded(self):
        self._target("deviation", "landing")

    def test_back_on_the_reference_in_time(self):
        self._target("recovery")

    def test_rms_during_the_delay_step(self):
        self._target("rms_during")

    def test_the_delay_estimate_follows_the_step(self):
        self._target("delay_follow")

    def test_thrust_never_at_both_limits_during_the_step(self):
        self._target("thrust")


if __name__ == "__main__":
    rospy.init_node("check_faults")
    rostest.rosrun("paced5g_sim", "check_faults", FaultTest, sys.argv)
