"""The onboard command arbiter and the link-loss failsafe: unit behaviour, then closed-loop
flights of the paper's UAV model (paced5g_control.model) through the cmd_vel conversion."""
import math

import numpy as np
import pytest

from paced5g_msgs import crazyflie_cmd as cf
from paced5g_tunnel.failsafe import BLIND, CUT, DESCEND, HOLD, FailsafeParams, LinkLossFailsafe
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
    assert arb.mode == FAILSAFE and arb.failsafe.phase == HOLD and 49 <= len(out) <= 51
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


# ---------------------------------------------------------------- closed-loop flights
model = pytest.importorskip("paced5g_control.model")
params = pytest.importorskip("paced5g_control.params")


def fly(mass=0.027, v0=(0.0, 0.0, 0.0), t_loss=2.0, t_end=10.0, resume=None, odom_until=None, **fs):
    """Model (paper eqs. 1-4) at 500 Hz, odometry 100 Hz, edge hover commands 30 Hz until
    ``t_loss`` (and again from ``resume``), arbiter ticked at 50 Hz; cmd_vel goes back through
    crazyflie_cmd as the simulator does. The floor is z = 0. Returns (log, command times)."""
    mp = params.ModelParams(mass=mass)
    arb = CommandArbiter(10.0, dict(fs))
    x = np.array([0.5, -0.3, 1.0, v0[0], v0[1], v0[2], 0.0, 0.0])
    u = np.zeros(3)
    dt, t = 0.002, 0.0
    next_cmd = next_tick = next_odom = 0.0
    log = []
    command_times = []

    def apply(fields):
        return np.array(cf.twist_fields_to_command(**fields)[:3])

    while t < t_end:
        if t >= next_odom and (odom_until is None or t < odom_until):
            arb.on_odometry(t, x[:3], x[3:6])
            next_odom += 0.01
        if (t < t_loss or (resume is not None and t >= resume)) and t >= next_cmd:
            f = arb.on_command(mass * 9.81, 0.0, 0.0, 0.0, t)   # what a converged MPC sends
            command_times.append(t)
            next_cmd += 1.0 / 30.0
            u = apply(f)
        if t >= next_tick:
            f = arb.tick(t)
            next_tick += 0.02
            if f is not None:
                u = apply(f)
        x = model.rk4_step(x, u, mp, dt)
        if x[2] <= 0.0:                                    # ground contact
            x[2], x[3:6] = 0.0, 0.0
        t += dt
        log.append((t, x.copy(), arb.mode, arb.failsafe.phase, u.copy()))
    return log, command_times


def phases(log, phase):
    return [r for r in log if r[3] == phase]


@pytest.mark.parametrize("mass, v0", [(0.027, (0.0, 0.0, 0.0)), (0.031, (0.0, 0.0, 0.0)), (0.027, (0.6, 0.4, 0.0))])
def test_link_loss_holds_then_lands_and_cuts_at_the_floor(mass, v0):
    log, command_times = fly(mass=mass, v0=v0)
    engage = next(r for r in log if r[2] == FAILSAFE)
    silent = engage[0] - command_times[-1]
    assert 0.25 <= silent <= 0.25 + 0.02 + 0.004                # timeout, then the next 50 Hz tick
    p0 = engage[1][:3]
    hold = phases(log, HOLD)
    dev = max(np.linalg.norm(r[1][:3] - p0) for r in hold)
    assert dev < (0.05 if v0 == (0.0, 0.0, 0.0) else 0.3)     # moving at 0.5 m/s when the link went
    assert abs(hold[-1][1][2] - p0[2]) < 0.05                 # no sink even with a 15 % heavier drone
    assert 1.95 <= hold[-1][0] - hold[0][0] <= 2.05
    desc = phases(log, DESCEND)
    rate = (desc[0][1][2] - desc[-1][1][2]) / (desc[-1][0] - desc[0][0])
    assert rate == pytest.approx(0.3, abs=0.04)
    cut = phases(log, CUT)[0]
    assert cut[1][2] <= 0.05 + 1e-3 and abs(cut[1][5]) < 0.45  # motors off just above the floor, slowly
    assert np.linalg.norm(cut[1][:2] - p0[:2]) < 0.1           # landed where it was held
    assert all(r[4][0] == 0.0 for r in log if r[3] == CUT)
    assert log[-1][1][2] == 0.0


def test_commands_resuming_mid_descent_hand_back_to_the_edge():
    log, _ = fly(resume=5.0, t_end=6.0)
    assert any(r[3] == DESCEND for r in log if r[0] < 5.0)
    after = [r for r in log if r[0] > 5.0 + 0.002]
    assert all(r[2] == EDGE and r[3] is None for r in after)
    assert after[-1][4][0] == pytest.approx(0.027 * 9.81, rel=1e-3)


def test_odometry_lost_too_flies_blind_then_cuts():
    log, _ = fly(odom_until=2.0, t_end=6.0)
    blind = phases(log, BLIND)
    assert blind and blind[0][0] < 2.3
    cut = phases(log, CUT)[0]
    assert cut[0] - blind[0][0] == pytest.approx(2.0, abs=0.03)
    assert min(r[1][2] for r in blind) > 0.5                   # a slow sink, not a drop
