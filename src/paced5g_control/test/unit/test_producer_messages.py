"""The producers' refilled messages are the messages they used to build afresh, byte for byte
(estimator_ros, trajectory_ros; genpy only, no master)."""
import io

import numpy as np
import pytest

rospy = pytest.importorskip("rospy")
from geometry_msgs.msg import Point, Vector3  # noqa: E402

from paced5g_control.estimation_core import Prediction  # noqa: E402
from paced5g_control.estimator_ros import fill_delay, fill_prediction, prediction_msg  # noqa: E402
from paced5g_control.trajectory_ros import fill_horizon, horizon_msg  # noqa: E402
from paced5g_msgs.msg import DelayEstimate, PredictedState, ReferenceHorizon, ReferencePoint  # noqa: E402


def _bytes(m):
    b = io.BytesIO()
    m.serialize(b)
    return b.getvalue()


def _built(pred, header_stamp, measurement_stamp, roll, pitch):
    """The node's message as it was built before the refill (nodes/state_estimator, _to_msg)."""
    m = PredictedState(tau=pred.tau, active=pred.active, predictor=pred.predictor, last_cmd_seq=pred.last_cmd_seq,
                       roll=float(roll), pitch=float(pitch), disturbance=Vector3(*pred.disturbance),
                       disturbance_state=pred.disturbance_state, clock_offset=pred.clock_offset,
                       clock_offset_error=pred.clock_offset_error, clock_synced=pred.clock_synced)
    m.header.stamp = header_stamp
    m.header.frame_id = "world"
    m.measurement_stamp = measurement_stamp
    m.measurement_received = rospy.Time.from_sec(pred.measurement_received)
    m.position = Point(*pred.x[0:3])
    m.velocity = Vector3(*pred.x[3:6])
    return m


def _predictions(rng):
    for k in range(20):
        uav = Prediction(bool(k % 3), rng.normal(0, 1, 8), float(rng.uniform(0, 0.2)), 100.0 + k, 100.03 + k,
                         "rollout", k, rng.normal(0, 1, 3), ("active", "frozen")[k % 2], 0.2 + 0.01 * k, 0.03,
                         bool(k % 2))
        obstacle = Prediction(bool(k % 2), rng.normal(0, 1, 6), 0.07, 99.0 + k, 99.02 + k, "ballistic", 0,
                              np.zeros(3), "off", 0.2, 0.03, True)
        yield uav, obstacle


def test_a_refilled_prediction_is_the_built_one_and_keeps_the_measurement_stamp():
    rng = np.random.default_rng(1)
    m_uav, m_ob = prediction_msg(), prediction_msg()
    for uav, ob in _predictions(rng):
        made = rospy.Time.from_sec(uav.measurement_received + 0.0004)
        stamp = rospy.Time(int(uav.measurement_stamp), 123456789)     # the odometry's own header stamp
        got = fill_prediction(m_uav, uav, made, stamp)
        assert got is m_uav and got.measurement_stamp is stamp        # the join key, untouched
        assert _bytes(got) == _bytes(_built(uav, made, stamp, uav.x[6], uav.x[7]))
        got = fill_prediction(m_ob, ob, made, rospy.Time(0))
        assert _bytes(got) == _bytes(_built(ob, made, rospy.Time(0), 0.0, 0.0))


class _Core:
    class delay:
        tau_hat, samples, rejected, method, changes = 0.0671, 40, 2, "cumulative", 1
    clock_offset, clock_offset_error, clock_synced = -0.2, 0.031, True


def test_a_refilled_delay_estimate_is_the_built_one():
    core, d = _Core(), _Core.delay
    m = None
    for seq in (5, 6):
        m = fill_delay(m, core, 0.07 + seq * 1e-3, seq, 12.5 + seq)
        ref = DelayEstimate(tau_new=0.07 + seq * 1e-3, tau_hat=d.tau_hat, samples=d.samples, rejected=d.rejected,
                            cmd_seq=seq, method=d.method, changes=d.changes, clock_offset=core.clock_offset,
                            clock_offset_error=core.clock_offset_error, clock_synced=core.clock_synced)
        ref.header.stamp = rospy.Time.from_sec(12.5 + seq)
        assert _bytes(m) == _bytes(ref)


def test_a_refilled_horizon_is_the_built_one_whatever_its_length():
    rng = np.random.default_rng(2)
    m = horizon_msg(1.0 / 30, "fast_circle")
    for n in (76, 76, 20, 90):
        P, V, A = (rng.normal(0, 1, (n, 3)) for _ in range(3))
        stamp = rospy.Time.from_sec(1000.0 + n)
        ref = ReferenceHorizon(dt=1.0 / 30, shape="fast_circle")
        ref.header.stamp, ref.header.frame_id = stamp, "world"
        ref.points = [ReferencePoint(Point(*p), Vector3(*v), Vector3(*a)) for p, v, a in zip(P, V, A)]
        assert _bytes(fill_horizon(m, stamp, P, V, A)) == _bytes(ref) and len(m.points) == n
