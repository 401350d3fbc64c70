"""The onboard failsafe flown in closed loop: the tunnel's arbiter and failsafe on the paper's UAV
model (paced5g_control) and on this package's simulator with the realistic mismatch preset (the
test bench may use both; the tunnel may not)."""
import math

import numpy as np
import pytest

from paced5g_control import model, params
from paced5g_msgs import crazyflie_cmd as cf
from paced5g_sim.closed_loop import SimPlant
from paced5g_tunnel.failsafe import BLIND, BRAKE, CUT, DESCEND, HOLD, FailsafeParams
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
        log.append((t, x.copy(), arb.mode, arb.failsafe.phase, u.copy(), arb.failsafe.hold_point))
    return log, command_times


def phases(log, phase):
    return [r for r in log if r[3] == phase]


def hold_overshoot(log):
    """Max distance [m] from the hold point once it is set (HOLD phase)."""
    hold = phases(log, HOLD)
    hp = np.array(hold[0][5])
    return max(np.linalg.norm(r[1][:3] - hp) for r in hold)


@pytest.mark.parametrize("mass, v0", [(0.027, (0.0, 0.0, 0.0)), (0.031, (0.0, 0.0, 0.0)), (0.027, (0.6, 0.4, 0.0))])
def test_link_loss_brakes_holds_then_lands_and_cuts_at_the_floor(mass, v0):
    log, command_times = fly(mass=mass, v0=v0, t_end=13.0)
    engage = next(r for r in log if r[2] == FAILSAFE)
    silent = engage[0] - command_times[-1]
    assert 0.25 <= silent <= 0.25 + 0.02 + 0.004                # timeout, then the next 50 Hz tick
    p0 = engage[1][:3]
    brake, hold = phases(log, BRAKE), phases(log, HOLD)
    assert (brake[-1][0] - brake[0][0] if brake else 0.0) < (1.0 if v0[0] else 0.03)   # at rest: straight to HOLD
    hp = np.array(hold[0][5])
    assert np.linalg.norm(hp - p0) < (0.25 if v0[0] else 0.01)  # 0.72 m/s: stopped within 25 cm
    assert hold_overshoot(log) < 0.05                           # no swing back through the point
    assert abs(hold[-1][1][2] - p0[2]) < 0.05                   # no sink even with a 15 % heavier drone
    hold_time = FailsafeParams().hold_time
    assert hold_time - 0.05 <= hold[-1][0] - hold[0][0] <= hold_time + 0.05
    desc = phases(log, DESCEND)
    rate = (desc[0][1][2] - desc[-1][1][2]) / (desc[-1][0] - desc[0][0])
    assert rate == pytest.approx(0.3, abs=0.04)
    cut = phases(log, CUT)[0]
    assert cut[1][2] <= 0.05 + 1e-3 and abs(cut[1][5]) < 0.45  # motors off just above the floor, slowly
    assert np.linalg.norm(cut[1][:2] - hp[:2]) < 0.05           # landed where it was held
    assert all(r[4][0] == 0.0 for r in log if r[3] == CUT)
    assert log[-1][1][2] == 0.0


def test_commands_resuming_mid_descent_hand_back_to_the_edge():
    log, _ = fly(resume=5.0, t_end=6.0, hold_time=2.0)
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


# --- on the simulator (config/crazyflie.yaml's preset: realistic) -------------------------------
def fly_sim(speed=0.5, heading=0.0, t_loss=4.0, t_end=7.5, **fs):
    """The simulated Crazyflie (driver, firmware, body, mocap with its filtered finite-difference
    velocity) from a hover at (0, 0, 1): an edge velocity loop (30 Hz, thrust for the truth's mass,
    as a converged MPC with its disturbance observer commands) ramps it to ``speed`` along
    ``heading`` [rad] within 1.5 s; the commands stop at ``t_loss``. Returns (log, truth at the
    last command, the plant). Log rows as fly()'s; odometry is the mocap's."""
    plant = SimPlant((0.0, 0.0, 1.0))
    sim, mp = plant.sim, params.ModelParams(mass=plant.cfg.physics.mass)
    arb = CommandArbiter(10.0, dict(fs))
    direction = np.array([math.cos(heading), math.sin(heading), 0.0])
    t = next_cmd = next_tick = 0.0
    odom, last, log = None, None, []
    while t < t_end:
        o = plant.odometry(t)
        if o is not None:
            odom = o
            arb.on_odometry(t, o.position, o.velocity)
        if t < t_loss and t >= next_cmd and odom is not None:
            v_ref = speed * min(1.0, t / 1.5) * direction
            p, v = np.asarray(odom.position), np.asarray(odom.velocity)
            a = 2.5 * (v_ref - v) + 0.23 * v                                 # + the model's drag
            a -= 1.5 * (p - np.dot(p, direction) * direction) * [1.0, 1.0, 0.0]  # stay on the line
            a[2] = 4.0 * (1.0 - p[2]) - 3.0 * v[2]
            u = model.input_for_acceleration(a + [0.0, 0.0, mp.gravity], mp)[0][0]
            sim.command(**arb.on_command(u[0], u[1], u[2], 0.0, t))
            next_cmd += 1.0 / 30.0
            last = plant.truth()
        if t >= next_tick:
            f = arb.tick(t)
            next_tick += 0.02
            if f is not None:
                sim.command(**f)
        sim.step()
        t = sim.t
        log.append((t, plant.truth(), arb.mode, arb.failsafe.phase, None, arb.failsafe.hold_point))
    return log, last, plant


@pytest.mark.parametrize("heading", [0.0, 2.3])
def test_on_the_realistic_simulator_the_brake_stops_it_and_the_hold_stays_within_5_cm(heading):
    log, last, plant = fly_sim(heading=heading)
    assert plant.cfg.mismatch == "realistic"
    assert np.linalg.norm(last[3:5]) == pytest.approx(0.5, abs=0.02)   # moving at 0.5 m/s when it stopped
    brake, hold = phases(log, BRAKE), phases(log, HOLD)
    assert 0.3 < brake[-1][0] - brake[0][0] < 1.0                       # measured 0.56-0.58 s
    assert hold_overshoot(log) < 0.05                                   # measured 1.4-1.8 cm
    assert np.linalg.norm(hold[-1][1][:3] - hold[0][5]) < 0.03          # still there 2 s later
    # from where the commands stopped: 0.25 s of silence at 0.5 m/s, the attitude lag, the brake
    away = max(np.linalg.norm(r[1][:3] - last[:3]) for r in brake + hold)
    assert 0.2 < away < 0.32                                            # measured 28.4-29.9 cm
    assert max(abs(r[1][2] - 1.0) for r in brake + hold) < 0.03         # altitude held


def test_on_the_realistic_simulator_holding_without_the_brake_overshoots():
    """The old law (hold the point where the failsafe engaged): what the brake is for."""
    log, _, _ = fly_sim(brake_time=0.0)
    assert not phases(log, BRAKE) and hold_overshoot(log) > 0.15      # measured 21.9 cm
