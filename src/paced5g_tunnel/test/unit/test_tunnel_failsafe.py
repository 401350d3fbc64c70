"""The onboard command arbiter and the link-loss failsafe, unit by unit (their closed-loop
flights on the UAV model are the test bench's: paced5g_sim/test/unit/test_failsafe_flights.py)."""
import math

import pytest

from paced5g_msgs import crazyflie_cmd as cf
from paced5g_tunnel.failsafe import BLIND, BRAKE, CUT, DESCEND, HOLD, FailsafeParams, LinkLossFailsafe
from paced5g_tunnel.onboard import EDGE, FAILSAFE, IDLE, UNLOCK, ZERO_TWIST, CommandArbiter

HOVER = 0.027 * 9.81


def ticks(arb, t0, t1, rate=50.0, odom=None):
    """Tick the arbiter from t0 to t1; ``odom``: position fed as fresh odometry at each tick."""
    out, t = [], t0
    while t < t1 - 1e-9:
        if odom is not None:
            arb.on_odometry(t, odom, (0.0, 0.0, 0.0))
        f = arb.tick(t)
        if f is not None:
            out.append((t, f))
        t += 1.0 / rate
    return out


def test_unlock_publishes_zero_thrust_at_10_hz_until_the_first_command():
    arb = CommandArbiter(10.0, {})
    out = ticks(arb, 0.0, 2.0)
    assert 19 <= len(out) <= 21 and all(f == ZERO_TWIST for _, f in out)
    fields = arb.on_command(0.3, 0.1, -0.05, 0.0, 2.0)
    assert fields == cf.command_to_twist_fields(0.3, 0.1, -0.05, 0.0)
    assert arb.mode == EDGE and ticks(arb, 2.0, 2.2) == []     # the edge drives; nothing extra
    assert CommandArbiter(0.0, {}).tick(0.0) is None            # unlock disabled


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_a_non_finite_command_never_reaches_the_motors(bad):
    arb = CommandArbiter(10.0, {})
    for args in [(bad, 0, 0, 0), (HOVER, bad, 0, 0), (HOVER, 0, bad, 0), (HOVER, 0, 0, bad)]:
        assert arb.on_command(*args, now=1.0) is None
    assert arb.refused == 4 and arb.commands == 0 and arb.mode == UNLOCK
    assert math.isclose(arb.failsafe.hover, HOVER)             # and does not bias the estimate


def test_silence_engages_the_failsafe_and_a_command_hands_back():
    arb = CommandArbiter(10.0, {"timeout": 0.25, "rate": 50.0})
    arb.on_odometry(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.0)
    assert ticks(arb, 0.0, 0.24) == [] and arb.mode == EDGE
    out = ticks(arb, 0.26, 1.26, odom=(0.0, 0.0, 1.0))
    assert arb.mode == FAILSAFE and arb.failsafe.phase == HOLD and 49 <= len(out) <= 51   # at rest: no brake
    assert arb.on_command(HOVER, 0.0, 0.0, 0.0, 1.3) is not None
    assert arb.mode == EDGE and arb.failsafe.phase is None and ticks(arb, 1.3, 1.5) == []


def test_disabled_failsafe_leaves_it_to_the_firmware():
    arb = CommandArbiter(10.0, {"enabled": False})
    arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.0)
    assert ticks(arb, 0.0, 3.0) == [] and arb.mode == IDLE


def test_params_are_validated():
    with pytest.raises(ValueError):
        FailsafeParams.from_dict({"tiemout": 1.0})
    with pytest.raises(ValueError):
        FailsafeParams.from_dict({"timeout": 0.0})
    with pytest.raises(ValueError):
        FailsafeParams.from_dict({"enabled": "yes"})
    with pytest.raises(ValueError):
        FailsafeParams.from_dict({"brake_gain": 0.0})
    assert FailsafeParams.from_dict({"timeout": "0.3"}).timeout == 0.3


def test_hold_law_signs_and_limits():
    fs = LinkLossFailsafe(FailsafeParams())
    fs.update_odometry(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    fs.engage(0.0)
    f, phi, theta, _ = fs.command(0.01)
    assert f == pytest.approx(HOVER) and phi == 0.0 and theta == 0.0
    fs.update_odometry(0.02, (-0.5, 0.0, 1.0), (0.0, 0.0, 0.0))     # behind in x: pitch forward (+x)
    assert fs.command(0.02)[2] > 0
    fs.update_odometry(0.03, (0.0, -0.5, 1.0), (0.0, 0.0, 0.0))     # short in y: roll negative (+y)
    assert fs.command(0.03)[1] < 0
    fs.update_odometry(0.04, (-50.0, 40.0, 1.0), (0.0, 0.0, 0.0))   # far away: tilt limited
    f, phi, theta, _ = fs.command(0.04)
    tilt = math.acos(math.cos(phi) * math.cos(theta))
    assert tilt <= fs.p.max_tilt + 1e-9
    fs.update_odometry(0.05, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0))     # far below: thrust limited
    assert fs.command(0.05)[0] <= fs.p.max_thrust * HOVER + 1e-12


def test_blind_then_cut_and_floor_cut():
    fs = LinkLossFailsafe(FailsafeParams(blind_time=2.0, blind_thrust=0.95))
    fs.engage(10.0)                                  # no odometry at all
    assert fs.phase == BLIND and fs.command(10.5)[0] == pytest.approx(0.95 * HOVER)
    assert fs.command(11.99)[0] > 0.0
    assert fs.command(12.01) == (0.0, 0.0, 0.0, 0.0) and fs.phase == CUT
    fs2 = LinkLossFailsafe(FailsafeParams())
    fs2.update_odometry(0.0, (0.0, 0.0, 0.02), (0.0, 0.0, 0.0))
    fs2.engage(0.0)                                  # already on the floor: motors stay off
    assert fs2.phase == CUT and fs2.command(0.1)[0] == 0.0
    fs3 = LinkLossFailsafe(FailsafeParams())
    fs3.update_odometry(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    fs3.engage(0.0)
    fs3.command(0.1)
    assert fs3.command(0.5)[0] == pytest.approx(fs3.p.blind_thrust * HOVER) and fs3.phase == BLIND  # stale odometry
    fs4 = LinkLossFailsafe(FailsafeParams())
    fs4.update_odometry(0.0, (0.0, float("nan"), 1.0), (0.0, 0.0, 0.0))
    fs4.engage(0.0)
    assert fs4.phase == BLIND                         # a NaN in the odometry is not flown on


def test_hover_estimate_follows_the_edge_commands():
    fs = LinkLossFailsafe(FailsafeParams(hover_tau=1.0))
    for k in range(90):                               # 3 s of a 10 % heavier drone, tilted 10 deg
        fs.observe_command(1.1 * HOVER / math.cos(0.17), 0.17, 0.0, k / 30.0)
    assert fs.hover == pytest.approx(1.1 * HOVER, rel=0.01)


def test_brake_decelerates_along_minus_v_with_bounded_tilt_and_holds_altitude():
    fs = LinkLossFailsafe(FailsafeParams(brake_gain=3.0))
    fs.update_odometry(0.0, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0))
    fs.engage(0.0)
    assert fs.phase == BRAKE and fs.hold_point is None
    f, phi, theta, _ = fs.command(0.02)                  # a = -1.5 m/s^2 along x: pitch back, roll 0
    assert theta == pytest.approx(math.atan2(-1.5, 9.81)) and phi == 0.0
    assert f == pytest.approx(HOVER * math.hypot(1.5, 9.81) / 9.81)
    fs.update_odometry(0.04, (0.02, 0.0, 1.0), (0.0, -3.0, 0.0))    # fast along -y: roll to +y, limited
    f, phi, theta, _ = fs.command(0.04)
    assert phi == pytest.approx(-fs.p.max_tilt, abs=1e-9) and abs(theta) < 1e-12
    fs.update_odometry(0.06, (0.03, -0.01, 0.9), (0.3, 0.0, 0.0))   # 10 cm low: more thrust, still braking
    assert fs.command(0.06)[0] > HOVER * math.hypot(0.9, 9.81) / 9.81 and fs.phase == BRAKE


def test_the_brake_ends_below_brake_speed_and_the_hold_point_is_where_it_ended():
    fs = LinkLossFailsafe(FailsafeParams(brake_speed=0.05, hold_time=2.0))
    fs.update_odometry(0.0, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0))
    fs.engage(0.0)
    fs.update_odometry(0.4, (0.2, 0.01, 1.02), (0.06, 0.0, 0.0))
    fs.command(0.4)
    assert fs.phase == BRAKE
    fs.update_odometry(0.5, (0.21, 0.01, 1.02), (0.03, 0.03, 0.0))    # 4.2 cm/s
    fs.command(0.5)
    assert fs.phase == HOLD and fs.hold_point == (0.21, 0.01, 1.0)    # altitude: the one at engagement
    fs.update_odometry(2.45, (0.21, 0.01, 1.0), (0.0, 0.0, 0.0))
    fs.command(2.45)
    assert fs.phase == HOLD                                           # hold_time counts from the hold
    fs.update_odometry(2.51, (0.21, 0.01, 1.0), (0.0, 0.0, 0.0))
    fs.command(2.51)
    assert fs.phase == DESCEND


def test_the_brake_gives_up_after_brake_time():
    fs = LinkLossFailsafe(FailsafeParams(brake_time=1.5))
    fs.update_odometry(0.0, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0))
    fs.engage(0.0)
    fs.update_odometry(1.49, (0.5, 0.0, 1.0), (0.5, 0.0, 0.0))       # still moving (a wind, a bad model)
    fs.command(1.49)
    assert fs.phase == BRAKE
    fs.update_odometry(1.5, (0.5, 0.0, 1.0), (0.5, 0.0, 0.0))
    fs.command(1.5)
    assert fs.phase == HOLD and fs.hold_point == (0.5, 0.0, 1.0)


def test_stale_odometry_while_braking_flies_blind():
    fs = LinkLossFailsafe(FailsafeParams())
    fs.update_odometry(0.0, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0))
    fs.engage(0.0)
    assert fs.phase == BRAKE
    assert fs.command(0.3)[0] == pytest.approx(fs.p.blind_thrust * HOVER) and fs.phase == BLIND
