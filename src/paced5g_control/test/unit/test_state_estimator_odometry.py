import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from paced5g_control.odometry import (
    StampGate,
    inside_volume,
    limit_problem,
    odometry_from_msg,
    stamp_to_sec,
    state_vector,
)
from paced5g_control.params import OdometryLimits
from paced5g_msgs.rotations import euler_zyx_to_quaternion, quaternion_to_euler_zyx


def fake_odometry(stamp=1.5, p=(0.1, 0.2, 0.8), v=(0.5, -0.3, 0.1), rpy=(0.1, -0.2, 0.3), cov0=0.0, q=None):
    """A duck-typed nav_msgs/Odometry."""
    qx, qy, qz, qw = q if q is not None else euler_zyx_to_quaternion(*rpy)
    return NS(header=NS(stamp=stamp),
              pose=NS(pose=NS(position=NS(x=p[0], y=p[1], z=p[2]), orientation=NS(x=qx, y=qy, z=qz, w=qw)),
                      covariance=[cov0] + [0.0] * 35),
              twist=NS(twist=NS(linear=NS(x=v[0], y=v[1], z=v[2]))))


@pytest.mark.parametrize("rpy", [(0, 0, 0), (0.1, -0.2, 0.3), (-0.5, 0.4, -2.5), (0.3, 1.2, 3.0)])
def test_euler_round_trip(rpy):
    np.testing.assert_allclose(quaternion_to_euler_zyx(*euler_zyx_to_quaternion(*rpy)), rpy, atol=1e-12)


def test_quaternion_matches_the_models_thrust_direction():
    # the model: thrust direction [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)] (yaw 0)
    phi, theta = 0.2, -0.3
    x, y, z, w = euler_zyx_to_quaternion(phi, theta, 0.0)
    col3 = [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)]  # R[:, 2]
    np.testing.assert_allclose(col3, [math.cos(phi) * math.sin(theta), -math.sin(phi),
                                      math.cos(phi) * math.cos(theta)], atol=1e-12)


def _zyx_matrix(roll, pitch, yaw):
    """R = Rz(yaw) Ry(pitch) Rx(roll), written out (independent of paced5g_msgs.rotations)."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    return np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) \
        @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])


def test_odometry_conversion():
    """Twist in the body frame (nav_msgs' child_frame_id, issue #14): read back as world velocity;
    the tilt as the model's yaw-0 angles of the same thrust axis."""
    s, reason = odometry_from_msg(fake_odometry(stamp=NS(to_sec=lambda: 2.25)))
    assert reason is None and s.stamp == 2.25 and s.active
    R = _zyx_matrix(0.1, -0.2, 0.3)
    x = state_vector(s)
    np.testing.assert_allclose(x[0:6], [0.1, 0.2, 0.8] + list(R @ [0.5, -0.3, 0.1]), atol=1e-12)
    phi, theta = x[6], x[7]   # the model's thrust axis at yaw 0 is R's third column
    np.testing.assert_allclose([math.cos(phi) * math.sin(theta), -math.sin(phi), math.cos(phi) * math.cos(theta)],
                               R[:, 2], atol=1e-12)
    assert s.yaw == pytest.approx(0.3)


def test_at_yaw_0_the_state_is_the_message():
    s, _ = odometry_from_msg(fake_odometry(rpy=(0.1, -0.2, 0.0)))
    R = _zyx_matrix(0.1, -0.2, 0.0)
    np.testing.assert_allclose(state_vector(s), [0.1, 0.2, 0.8] + list(R @ [0.5, -0.3, 0.1]) + [0.1, -0.2],
                               atol=1e-12)


def test_invalid_odometry_is_refused_with_a_reason():
    assert odometry_from_msg(fake_odometry(p=(0, math.nan, 0))) == (None, "non_finite")
    assert odometry_from_msg(fake_odometry(v=(0, 0, math.inf))) == (None, "non_finite")
    assert odometry_from_msg(fake_odometry(stamp=math.nan)) == (None, "non_finite")
    assert odometry_from_msg(fake_odometry(q=(0, 0, 0, 0))) == (None, "bad_quaternion")
    assert odometry_from_msg(fake_odometry(q=(0, 0, 0, 1.2))) == (None, "bad_quaternion")
    s, _ = odometry_from_msg(fake_odometry(q=(0, 0, 0, 1.005)))  # near-unit: normalised
    assert s.roll == 0.0 and s.pitch == 0.0


def test_inactive_obstacle_flag():
    assert not odometry_from_msg(fake_odometry(cov0=-1.0))[0].active
    assert not odometry_from_msg(fake_odometry(cov0=math.nan))[0].active
    assert odometry_from_msg(fake_odometry(cov0=0.01))[0].active


def test_stamp_to_sec():
    assert stamp_to_sec(3) == 3.0 and stamp_to_sec(NS(to_sec=lambda: 1.25)) == 1.25


def test_limits_refuse_what_no_flight_produces():
    lim = OdometryLimits()
    s, _ = odometry_from_msg(fake_odometry(p=(9.9, -9.9, -0.9), v=(11.0, 11.0, 11.0)))   # 19.05 m/s
    assert limit_problem(s, lim) is None
    for p in ((1e6, 0, 1), (0, -10.01, 1), (0, 0, -1.01), (0, 0, 10.5)):
        assert limit_problem(odometry_from_msg(fake_odometry(p=p))[0], lim) == "outside_volume", p
    assert limit_problem(odometry_from_msg(fake_odometry(v=(0, 20.01, 0)))[0], lim) == "too_fast"
    tight = OdometryLimits(volume_min=(0.0, 0.0, 0.0), volume_max=(1.0, 1.0, 1.0), max_speed=1.0)
    assert limit_problem(odometry_from_msg(fake_odometry(p=(0.5, 0.5, 1.5)))[0], tight) == "outside_volume"
    assert inside_volume((0.5, 0.5, 0.5), tight) and not inside_volume((0.5, math.nan, 0.5), tight)
    with pytest.raises(ValueError):
        OdometryLimits.from_dict({"volume_min": [0, 0, 0], "volume_max": [1, 1, 0]})


def test_stamp_gate_rules():
    lim = OdometryLimits()
    g = StampGate(lim)
    assert g.check(10.0, 10.03) == (None, False)             # no baseline: anything finite
    assert g.check(10.0, 10.04) == ("out_of_order", False)   # repeated
    assert g.check(9.99, 10.05) == ("out_of_order", False)
    # a jump ahead: 0.5 s of stamp in 0.03 s of arrival (lag 0.03 -> -0.44)
    assert g.check(10.5, 10.06) == ("future", False)
    assert g.check(10.05, 10.06) == (None, False)             # ... but within tolerance is fine
    # with a clock offset (onboard = edge + offset): measured after it arrived
    assert g.check(10.2, 10.10, offset=0.0) == ("future", False)
    assert g.check(10.2 + 0.3, 10.10 + 0.3 + 0.2, offset=0.3) == (None, False)  # arrived later: fine


def test_stamp_gate_resyncs_after_resync_after_of_refusals():
    g = StampGate(OdometryLimits(resync_after=0.2))
    assert g.check(100.0, 0.0) == (None, False)              # a bogus baseline
    results = [g.check(0.01 * k, 0.01 * k + 0.03) for k in range(1, 30)]
    first_ok = [r for r in results if r[1]]
    assert len(first_ok) == 1 and first_ok[0][0] == "out_of_order"
    k = results.index(first_ok[0])
    assert all(r == ("out_of_order", False) for r in results[:k]) and all(r == (None, False) for r in results[k + 1:])
    assert g.last_stamp == pytest.approx(0.29)


def test_stamp_gate_refuses_a_released_queue_as_late_and_follows_a_lasting_lag_after_late_resync_after():
    g = StampGate(OdometryLimits())
    for k in range(300):                                      # 3 s at 100 Hz, 30 ms uplink
        assert g.check(0.01 * k, 0.01 * k + 0.03) == (None, False)
    # a 4 s stall: the 400 samples measured meanwhile arrive within 0.25 s, then fresh ones again
    released = [g.check(3.0 + 0.01 * k, 7.0 + 0.25 * k / 400) for k in range(400)]
    # lag 4 s - 9.375 ms per sample: those more than late_tolerance above 30 ms are refused, and
    # none of them becomes a baseline
    n_late = sum(r == ("late", False) for r in released)
    assert n_late == 392 and not any(r[1] for r in released)
    assert all(r == (None, False) for r in released[n_late:])    # the tail, measured just before the release
    assert g.check(7.3, 7.33) == (None, False)
    # the uplink delay rises for good by 0.5 s: refused until late_resync_after, then the newest
    # is the new baseline, and the next ones are fine
    out = [g.check(7.31 + 0.01 * k, 7.84 + 0.01 * k) for k in range(150)]
    k_resync = next(i for i, r in enumerate(out) if r[1])
    assert out[k_resync][0] == "late" and 0.95 <= 0.01 * k_resync <= 1.05
    assert all(r == ("late", False) for r in out[:k_resync]) and all(r == (None, False) for r in out[k_resync + 1:])


def test_a_stall_longer_than_the_window_still_refuses_its_released_queue():
    """The window's last minimum never expires by time alone: after 12 s of silence (longer than
    jump_window) the released queue must not become the baseline sample by sample."""
    g = StampGate(OdometryLimits())
    for k in range(300):
        assert g.check(0.01 * k, 0.01 * k + 0.03) == (None, False)
    released = [g.check(3.0 + 0.01 * k, 15.0 + 0.3 * k / 1200) for k in range(1200)]
    n_late = sum(r[0] == "late" for r in released)
    assert n_late >= 1150 and not any(r[1] for r in released[:n_late])
    assert all(r == (None, False) for r in released[n_late:])


def test_a_non_finite_stamp_is_refused_and_never_becomes_the_baseline():
    gate = StampGate(OdometryLimits())
    assert gate.check(1.0, 1.05) == (None, False)
    for t in range(40):   # well past resync_after: a NaN never resyncs, the next genuine one is taken
        assert gate.check(math.nan if t % 2 else math.inf, 1.1 + 0.1 * t) == ("non_finite", False)
    assert gate.last_stamp == 1.0
    assert gate.check(5.0, 5.05) == (None, False) and gate.last_stamp == 5.0
