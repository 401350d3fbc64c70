"""Motion capture, the thrown ball, scenarios and the real-time pacer."""
import math
import os
import statistics

import pytest
import yaml

from paced5g_sim.mocap import MarkerTrack, Mocap, MocapParams
from paced5g_sim.obstacle import Ball, Throw, launch_velocity
from paced5g_sim.pacer import Pacer
from paced5g_sim.scenario import Scenario, load
from paced5g_sim.sim import CrazyflieSim, load_config

G = 9.81
HERE = os.path.dirname(os.path.abspath(__file__))


# --- mocap -------------------------------------------------------------------------------------
def test_mocap_position_noise_has_the_configured_std():
    import random

    tr = MarkerTrack(MocapParams(position_noise=0.0005), random.Random(3))
    xs = [tr.sample((1.0, 2.0, 3.0))[0][0] for _ in range(4000)]
    assert statistics.mean(xs) == pytest.approx(1.0, abs=5e-5)
    assert statistics.pstdev(xs) == pytest.approx(0.0005, rel=0.08)


def test_mocap_velocity_is_estimated_from_positions_with_a_lag():
    import random

    p = MocapParams(position_noise=0.0003, velocity_cutoff=20.0)
    tr = MarkerTrack(p, random.Random(4))
    dt = 1.0 / p.rate
    assert tr.sample((0.0, 0.0, 0.0))[2] == (0.0, 0.0, 0.0)   # one sample: no velocity yet
    # constant velocity: the estimate converges to it
    vs = [tr.sample((0.5 * k * dt, 0.0, 0.0))[2][0] for k in range(1, 400)]
    assert statistics.mean(vs[50:]) == pytest.approx(0.5, abs=0.005)
    assert statistics.pstdev(vs[50:]) < 0.05
    # constant acceleration: a lag of half a sample plus the filter's 1/(2 pi fc)
    tr = MarkerTrack(MocapParams(position_noise=0.0, velocity_cutoff=20.0), random.Random(5))
    a = 2.0
    for k in range(200):
        v = tr.sample((0.5 * a * (k * dt) ** 2, 0.0, 0.0))[2][0]
    t = 199 * dt
    alpha = 1.0 - math.exp(-2.0 * math.pi * 20.0 * dt)
    lag = dt / 2.0 + dt * (1.0 - alpha) / alpha      # discrete first-order filter delay
    assert (a * t - v) / a == pytest.approx(lag, rel=0.05)


def test_mocap_samples_on_a_fixed_grid():
    m = Mocap(MocapParams(rate=100.0))
    due = [k for k in range(1000) if m.due(k * 0.002)]
    assert len(due) == 200 and all(b - a == 5 for a, b in zip(due, due[1:]))


# --- ball --------------------------------------------------------------------------------------
def test_ballistic_path_matches_the_closed_form():
    p0, v0 = (2.0, -1.0, 1.2), (-1.5, 0.8, 3.0)
    ball = Ball([Throw(t=1.0, start=p0, velocity=v0)], floor_z=0.0, gravity=G)
    ball.update(0.5)
    assert not ball.active and ball.launches == 0
    for t in (1.0, 1.13, 1.5, 1.71):
        ball.update(t)
        s = t - 1.0
        assert ball.active
        assert ball.position == pytest.approx((2.0 - 1.5 * s, -1.0 + 0.8 * s, 1.2 + 3.0 * s - 0.5 * G * s * s))
        assert ball.velocity == pytest.approx((-1.5, 0.8, 3.0 - G * s))
    # lands when 1.2 + 3 s - g s^2 / 2 = 0
    s_land = (3.0 + math.sqrt(9.0 + 2 * G * 1.2)) / G
    ball.update(1.0 + s_land - 1e-3)
    assert ball.active
    ball.update(1.0 + s_land + 1e-3)
    assert not ball.active


def test_aim_at_the_uav_passes_through_its_extrapolated_position():
    th = Throw.from_dict({"t": 2.0, "start": [1.5, -2.0, 1.0], "aim": {"target": "uav", "lead_time": 0.8}})
    ball = Ball([th])
    uav_p, uav_v = (0.3, -0.9, 0.8), (-0.4, -0.3, 0.0)
    ball.update(2.0, uav_p, uav_v)
    ball.update(2.8, (9, 9, 9), (9, 9, 9))   # later UAV states do not steer the ball
    assert ball.position == pytest.approx((0.3 - 0.32, -0.9 - 0.24, 0.8), abs=1e-12)


def test_aim_offset_relative_start_and_a_second_throw():
    throws = [{"t": 1.0, "start_from_uav": [0.0, 2.0, 0.0], "aim": {"target": [0.0, 0.0, 1.0], "lead_time": 0.5,
                                                                   "offset": [0.1, 0.0, 0.0]}},
              {"t": 3.0, "start": [0.0, 0.0, 2.0], "velocity": [0.0, 0.0, 0.0]}]
    ball = Ball([Throw.from_dict(d) for d in throws])
    ball.update(1.0, (1.0, 1.0, 1.0))
    assert ball.position == (1.0, 3.0, 1.0)
    ball.update(1.5)
    assert ball.position == pytest.approx((0.1, 0.0, 1.0))
    ball.update(2.9)
    assert not ball.active
    ball.update(3.0)
    assert ball.active and ball.launches == 2 and ball.position == (0.0, 0.0, 2.0)


def test_launch_velocity_inverts_the_flight():
    v = launch_velocity((0, 0, 0), (2.0, 1.0, 0.5), 0.8, G)
    assert v[0] * 0.8 == pytest.approx(2.0) and v[2] * 0.8 - 0.5 * G * 0.64 == pytest.approx(0.5)


@pytest.mark.parametrize("bad", [{"start": [0, 0, 1], "velocity": [0, 0, 0]}, {"t": 1, "velocity": [0, 0, 0]},
                                 {"t": 1, "start": [0, 0, 1]}, {"t": 1, "start": [0, 1], "velocity": [0, 0, 0]},
                                 {"t": 1, "start": [0, 0, 1], "aim": {"lead_time": 0}},
                                 {"t": 1, "start": [0, 0, 1], "velocity": [0, 0, 0], "spin": 3}])
def test_bad_throws_are_clear_errors(bad):
    with pytest.raises(ValueError):
        Throw.from_dict(bad)


# --- scenarios ---------------------------------------------------------------------------------
def test_scenario1_starts_on_the_floor_at_the_circles_first_point():
    from paced5g_control.trajectory import make_shape

    with open(os.path.join(HERE, "..", "..", "..", "paced5g_control", "config", "trajectory.yaml")) as f:
        traj = yaml.safe_load(f)["trajectory_generator"]
    sc = load("scenario1")
    first = make_shape(traj)(0.0)[0]
    assert sc.start == pytest.approx((first[0], first[1], 0.0))
    assert sc.throws == [] and not sc.held_until_thrust


def test_scenario2_throws_twice_at_the_uav():
    sc = load("scenario2")
    assert [(th.t, th.ball) for th in sc.throws] == [(8.0, 0), (13.0, 0), (15.0, 0), (15.0, 1)]   # then a pair
    assert all(th.aim_uav and th.lead_time == pytest.approx(0.8) for th in sc.throws[:3])


def test_scenario_errors_are_clear():
    with pytest.raises(ValueError, match="unknown"):
        Scenario.from_dict({"name": "x", "wind": 3})
    with pytest.raises(ValueError, match="below the floor"):
        Scenario.from_dict({"uav": {"start": [0, 0, -1]}})
    with pytest.raises(FileNotFoundError, match="scenario1"):
        load("no_such_scenario")


def test_inactive_obstacle_is_reported_as_such_and_reacquired():
    cfg, _ = load_config()
    sc = Scenario.from_dict({"time_origin": "start", "uav": {"start": [0, 0, 0]},
                             "obstacle": {"throws": [{"t": 0.1, "start": [1, 0, 0.3], "velocity": [0, 0, 0]}]}})
    sim = CrazyflieSim(cfg, sc)
    seen = []
    for _ in range(300):
        sim.step()
        if sim.mocap_due():
            seen.append(sim.sample_mocap()["obstacle_0"])
    active = [s[0] for s in seen]
    # inactive before 0.1 s, then flying ~0.25 s until it drops below the floor
    assert active[:10] == [False] * 10 and any(active) and active[-1] is False
    first = active.index(True)
    assert seen[first][3] == (0.0, 0.0, 0.0)             # no velocity from a single sample
    assert seen[first + 3][3][2] < -0.1                   # then a falling estimate
    assert sim.ground_truth()["obstacle_active"] is False


# --- pacer -------------------------------------------------------------------------------------
class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_pacer_runs_due_steps_catches_up_and_counts_overruns():
    clk = FakeClock()
    p = Pacer(0.002, rtf=0.5, max_lag=0.1, clock=clk)
    p.start()
    assert p.due(0) == 1 and p.due(1) == 0
    assert p.sleep_time(1) == pytest.approx(0.004)     # rtf 0.5: a 2 ms step every 4 ms
    clk.t += 0.02
    assert p.due(1) == 5                               # 20 ms late: catch up five steps
    clk.t += 1.0                                       # a long stall: skip, do not burst
    assert p.due(6) == 1 and p.overruns == 1 and p.skipped_time == pytest.approx(1.0, abs=0.01)
