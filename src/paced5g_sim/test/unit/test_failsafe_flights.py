"""The onboard failsafe flown on the paper's UAV model: the tunnel's arbiter and failsafe in a
closed loop with paced5g_control's model (the test bench may use both; the tunnel may not)."""
import numpy as np
import pytest

from paced5g_control import model, params
from paced5g_msgs import crazyflie_cmd as cf
from paced5g_tunnel.failsafe import BLIND, CUT, DESCEND, HOLD
from paced5g_tunnel.onboard import EDGE, FAILSAFE, CommandArbiter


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
