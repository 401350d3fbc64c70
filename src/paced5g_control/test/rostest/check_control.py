#!/usr/bin/env python3
"""rostest node: checks on the four control pods flying scripted_drone.py.

Commands finite, inside the input bounds and the roll/pitch rate bounds, seq +1 each,
duration Ts; every stamp taken before its solve (stamp + solve time <= arrival); the drone
follows the reference (ground truth against points[0] of each reference, due at its stamp);
the odometry gap shows up as a stale state and fallback commands, the inactive obstacle as
"obstacle_absent" (the mpc's counters, read from its 1 Hz status on ``diagnostics``). (The
30 +- 2 Hz rate is rostest's hztest, next to this node in control.test.)
"""
import bisect
import math
import threading
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray

from paced5g_control.params import NmpcConfig
from paced5g_msgs.msg import ControlStamped, MpcDiagnostics, ReferenceHorizon, SimGroundTruth
from paced5g_msgs.ros_diagnostics import TOPIC as DIAGNOSTICS
from paced5g_msgs.ros_diagnostics import status_values

RUN = 14.0          # seconds of flight after the first command
TIMEOUT = 150.0     # a first start may compile the solver (~15 s) while the mpc waits for it


class ControlTest(unittest.TestCase):
    def setUp(self):
        self.nmpc = NmpcConfig.from_dict(rospy.get_param("nmpc"))
        self.gap_at = float(rospy.get_param("~gap_at"))
        self.cond = threading.Condition()
        self.cmds, self.diags, self.refs, self.truth, self.status = [], [], [], [], []
        rospy.Subscriber("cmd_stamped", ControlStamped, self.on_cmd, queue_size=100, tcp_nodelay=True)
        rospy.Subscriber(DIAGNOSTICS, DiagnosticArray, self.on_status, queue_size=10)
        for topic, cls, store in (("mpc/diagnostics", MpcDiagnostics, self.diags),
                                  ("reference", ReferenceHorizon, self.refs),
                                  ("sim/ground_truth", SimGroundTruth, self.truth)):
            rospy.Subscriber(topic, cls, self._store, store, queue_size=100, tcp_nodelay=True)

    def on_cmd(self, msg):
        arrival = rospy.get_time()
        with self.cond:
            self.cmds.append((arrival, msg))
            self.cond.notify_all()

    def on_status(self, msg):
        with self.cond:
            self.status.extend(status_values(s) for s in msg.status if s.name == "mpc")

    def _store(self, msg, store):
        with self.cond:
            store.append(msg)
            self.cond.notify_all()

    def test_closed_loop(self):
        with self.cond:
            ok = self.cond.wait_for(lambda: self.cmds and self.cmds[-1][0] - self.cmds[0][0] >= RUN, timeout=TIMEOUT)
            self.assertTrue(ok, "no %.0f s of commands (got %d)" % (RUN, len(self.cmds)))
            cmds, diags, refs, truth = list(self.cmds), list(self.diags), list(self.refs), list(self.truth)
            status = list(self.status)
        c = self.nmpc
        u = np.array([[m.thrust, m.roll, m.pitch] for _, m in cmds])
        self.assertTrue(np.all(np.isfinite(u)))
        self.assertTrue(np.all(u >= c.u_min - 1e-9) and np.all(u <= c.u_max + 1e-9), "a command is out of bounds")
        seqs = [m.seq for _, m in cmds]
        self.assertEqual(seqs, list(range(1, len(seqs) + 1)))
        du = np.abs(np.diff(u[:, 1:3], axis=0))
        self.assertLessEqual(du[:, 0].max(), c.dphi_max + 1e-9)
        self.assertLessEqual(du[:, 1].max(), c.dtheta_max + 1e-9)
        self.assertTrue(all(abs(m.duration - c.Ts) < 1e-9 for _, m in cmds))

        # every stamp was taken before its solve: stamp + solve time <= arrival here
        by_seq = {d.seq: d for d in diags}
        matched = 0
        for arrival, m in cmds:
            d = by_seq.get(m.seq)
            if d is None:
                continue
            matched += 1
            self.assertEqual(d.header.stamp, m.header.stamp)
            self.assertEqual(d.mode, m.mode)
            self.assertLessEqual(m.header.stamp.to_sec() + d.solve_time, arrival + 1e-3)
        self.assertGreater(matched, 0.9 * len(cmds))
        solved = [d for d in diags if d.solver]
        self.assertGreater(len(solved), 0.8 * len(cmds))
        self.assertTrue(all(d.solve_time > 0 for d in solved))

        # the loop closes: the drone follows the reference (points[0] is due at the stamp)
        t0 = cmds[0][0]
        ts = [g.header.stamp.to_sec() for g in truth]
        errs = []
        for r in refs:
            t = r.header.stamp.to_sec()
            if t0 + 4.0 <= t <= t0 + self.gap_at:          # settled, before the gap
                i = min(bisect.bisect_left(ts, t), len(ts) - 1)
                if abs(ts[i] - t) < 0.01:
                    p, q = truth[i].position, r.points[0].position
                    errs.append(math.sqrt((p.x - q.x) ** 2 + (p.y - q.y) ** 2 + (p.z - q.z) ** 2))
        self.assertGreater(len(errs), 60)
        rms = math.sqrt(np.mean(np.square(errs)))
        self.assertLess(rms, 0.05, "tracking RMS %.3f m" % rms)

        # the gap in the odometry: stale state -> fallback, still sending; obstacle absent counted
        # (the last 1 Hz status: at most a second old, the gap lies well before the end)
        self.assertTrue(status, "no mpc status on %s" % DIAGNOSTICS)
        last = status[-1]
        self.assertGreater(last["state_stale"], 0)
        self.assertGreater(last["mode_shifted"] + last["mode_hover"], 0)
        self.assertGreater(last["obstacle_absent"], 0.8 * last["seq"])
        self.assertEqual(last["sent"], last["seq"])
        self.assertGreater(last["seq"], 0.8 * len(cmds))
        rospy.loginfo("check_control: %d commands, tracking RMS %.4f m, solve p50 %.2f ms, counters %s", len(cmds),
                      rms, 1e3 * np.median([d.solve_time for d in solved]), {k: v for k, v in last.items() if v})


if __name__ == "__main__":
    rospy.init_node("check_control")
    rostest.rosrun("paced5g_control", "check_control", ControlTest)
