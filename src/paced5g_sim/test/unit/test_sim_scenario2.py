"""End to end without the edge: a plain PD controller on the mocap odometry flies the mission's
fast circle through the cmd_vel chain, and scenario 2's throws really threaten the drone."""
import math

import pytest

from paced5g_msgs.crazyflie_cmd import command_to_twist_fields
from paced5g_sim.scenario import load
from paced5g_sim.sim import CrazyflieSim, load_config

CFG, _ = load_config()
HOLD, R, SPEED, Z = 3.0, 1.0, 0.5, 0.8


def reference(t):
    """The mission's reference: hold (0, 1, 0.8), then the fast circle (paced5g_control's Circle)."""
    if t < HOLD:
        return (0.0, 1.0, Z), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    w, s = SPEED / R, t - HOLD
    return ((R * math.sin(w * s), R * math.cos(w * s), Z), (R * w * math.cos(w * s), -R * w * math.sin(w * s), 0.0),
            (-R * w * w * math.sin(w * s), -R * w * w * math.cos(w * s), 0.0))


def pd_command(pos, vel, t, m=CFG.physics.mass, g=CFG.physics.gravity):
    p_r, v_r, a_r = reference(t)
    a = [ar + 6.0 * (pr - p) + 4.0 * (vr - v) for pr, p, vr, v, ar in zip(p_r, pos, v_r, vel, a_r)]
    tx, ty, tz = m * a[0], m * a[1], m * (a[2] + g)
    F = math.sqrt(tx * tx + ty * ty + tz * tz)
    f = command_to_twist_fields(F, math.asin(-ty / F), math.atan2(tx, tz))
    return f["linear_x"], f["linear_y"], f["linear_z"], f["angular_z"]


def test_scenario2_throws_pass_close_to_the_drone_flying_the_circle():
    sim = CrazyflieSim(CFG, load("scenario2"))
    sim.command(0.0, 0.0, 0.0, 0.0)                  # unlock, as the onboard tunnel does
    odo = None
    closest = {}
    track_err = []
    for _ in range(int(17.0 / CFG.dt)):
        if sim.mocap_due():
            odo = sim.sample_mocap()["uav"]
            t = sim.scenario_time or 0.0
            sim.command(*pd_command(odo[1], odo[3], t))
            if t > 4.0:
                track_err.append(math.dist(odo[1], reference(t)[0]))
        sim.step()
        for i, b in enumerate(sim.balls):
            if b.active:
                d = math.dist(b.position, sim.quad.position)
                closest[i, b.launches] = min(closest.get((i, b.launches), math.inf), d)
    assert max(track_err) < 0.15                     # the chain flies: the PD tracks the circle
    assert sorted(closest) == [(0, 1), (0, 2), (0, 3), (1, 1)] and sim.ball.launches == 3
    # aimed 0.8 s ahead at constant velocity: the circle bends away by ~r (1 - cos 0.4) = 8 cm;
    # the pair's second ball leads by the acceleration too
    assert all(d < 0.15 for d in closest.values()), closest
    assert sim.counts["obstacle_hits"] >= 1          # nothing avoids it here: it does hit
    assert sim.counts["rejected_nonfinite"] == 0 and sim.counts["clamped_angle"] == 0
    assert sim.scenario_time == pytest.approx(17.0, abs=0.1)
