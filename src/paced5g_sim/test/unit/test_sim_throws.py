"""Several balls in the simulator, the throw sampler, the reachability bound and the batch
statistics of bench_throws (issue 17). ROS-free; no timing."""
import math
import random

import numpy as np
import pytest

from paced5g_sim import throws as T
from paced5g_sim.obstacle import Throw, launch_velocity, make_balls, side_shift
from paced5g_sim.scenario import Scenario, load
from paced5g_sim.sim import CrazyflieSim, load_config

G = 9.81


def circle(t):
    """The fast circle (1 m at 0.5 m/s, z 0.8) as a path."""
    return (math.sin(0.5 * t), math.cos(0.5 * t), 0.8)


# --- balls in the simulator ----------------------------------------------------------------------
def test_a_pair_flies_as_two_balls_each_on_its_own_mocap_stream():
    cfg, _ = load_config()
    sc = Scenario.from_dict({"time_origin": "start", "uav": {"start": [0, 0, 0]}, "obstacle": {"throws": [
        {"t": 0.1, "start": [2, 0, 1], "aim": {"target": [0, 0, 1], "lead_time": 0.5}},
        {"t": 0.1, "ball": 1, "start": [-2, 0, 1], "aim": {"target": [0, 0, 1], "lead_time": 0.5}}]}})
    sim = CrazyflieSim(cfg, sc)
    assert sim.ball_names == ["obstacle_0", "obstacle_1"] and sim.ball is sim.balls[0]
    seen = []
    for _ in range(int(0.35 / cfg.dt)):
        sim.step()
        if sim.mocap_due():
            seen.append(sim.sample_mocap())
    last = seen[-1]
    assert set(last) == {"uav", "obstacle_0", "obstacle_1"}
    assert last["obstacle_0"][0] and last["obstacle_1"][0]
    # ~0.24 s after launch: ~1 m in from each side, mirror images (noise 0.3 mm)
    x0, x1 = last["obstacle_0"][1][0], last["obstacle_1"][1][0]
    assert 0.9 < x0 < 1.1 and x1 == pytest.approx(-x0, abs=0.002)
    gt = sim.ground_truth()
    assert gt["obstacles_active"] == [True, True] and len(gt["obstacles_position"]) == 2
    # the single fields carry the nearer active ball (the UAV sits at the origin: a tie broken by order)
    assert gt["obstacle_active"] and gt["obstacle_position"] in gt["obstacles_position"]
    assert sim.stats()["obstacle_launches"] == 2


def test_the_single_ground_truth_fields_follow_the_nearest_active_ball():
    cfg, _ = load_config()
    sc = Scenario.from_dict({"time_origin": "start", "uav": {"start": [0, 0, 0]}, "obstacle": {"throws": [
        {"t": 0.0, "start": [3, 0, 2], "velocity": [0, 0, 0]},
        {"t": 0.0, "ball": 1, "start": [0.5, 0, 2], "velocity": [0, 0, 0]}]}})
    sim = CrazyflieSim(cfg, sc)
    sim.step()
    assert sim.ground_truth()["obstacle_position"][0] == pytest.approx(0.5)


def test_aims_lead_the_drone_by_velocity_acceleration_or_not_and_move_to_the_side():
    p, v, a = (0.0, 1.0, 0.8), (0.5, 0.0, 0.0), (0.0, -0.25, 0.0)
    base = {"t": 0.0, "start": [3.0, 1.0, 1.0]}
    out = {}
    for pred in ("none", "velocity", "acceleration"):
        th = Throw.from_dict(dict(base, aim={"target": "uav", "lead_time": 0.8, "predict": pred}))
        b = make_balls([th])[0]
        b.update(0.0, p, v, a)
        b.update(0.8)
        out[pred] = b.position
    assert out["none"] == pytest.approx(p)
    assert out["velocity"] == pytest.approx((0.4, 1.0, 0.8))
    assert out["acceleration"] == pytest.approx((0.4, 1.0 - 0.5 * 0.25 * 0.64, 0.8))
    # side: 0.2 m to the left of the ball's travel (it flies toward -x, so left is -y)
    assert side_shift((3.0, 1.0, 1.0), (0.0, 1.0, 0.8), 0.2) == pytest.approx((0.0, 0.8, 0.8))
    th = Throw.from_dict(dict(base, aim={"target": [0.0, 1.0, 0.8], "lead_time": 0.5, "side": -0.2}))
    b = make_balls([th])[0]
    b.update(0.0)
    b.update(0.5)
    assert b.position == pytest.approx((0.0, 1.2, 0.8))


def test_throw_file_errors_are_clear():
    with pytest.raises(ValueError, match="predict"):
        Throw.from_dict({"t": 1, "start": [0, 0, 1], "aim": {"target": "uav", "predict": "psychic"}})
    with pytest.raises(ValueError, match="ball"):
        Throw.from_dict({"t": 1, "ball": -1, "start": [0, 0, 1], "velocity": [0, 0, 0]})


def test_scenario2_has_a_pair_after_the_two_single_throws():
    sc = load("scenario2")
    by_t = {}
    for th in sc.throws:
        by_t.setdefault(th.t, []).append(th.ball)
    assert [sorted(b) for _t, b in sorted(by_t.items())] == [[0], [0], [0, 1]]


# --- sampler -----------------------------------------------------------------------------------
def test_sampler_is_seeded_and_keeps_to_its_ranges():
    s = T.ThrowSampler()
    ev = T.schedule(7, 400, 4.0, 4.0, circle, s)
    assert [e.t for e in ev] == [e.t for e in T.schedule(7, 400, 4.0, 4.0, circle, s)]
    kinds = [e.kind for e in ev]
    assert 0.14 < kinds.count("pair") / 400.0 < 0.26 and set(kinds) == set(T.KINDS)
    for k, e in enumerate(ev):
        assert 4.0 + 4.0 * k <= e.t <= 4.5 + 4.0 * k
        assert len(e.throws) == (2 if e.kind == "pair" else 1)
        assert [th.ball for th in e.throws] == list(range(len(e.throws)))
        for th, aim in zip(e.throws, e.aims):
            assert s.flight_time[0] <= th.lead_time <= s.flight_time[1]
            assert s.height[0] <= th.start[2] <= s.height[1]
            r = math.hypot(th.start[0] - th.aim_point[0], th.start[1] - th.aim_point[1])
            assert 1.3 < r < 3.9
            off = math.dist(th.aim_point, aim)
            if e.kind == "side":
                assert s.side[0] - 1e-9 <= off <= s.side[1] + 1e-9
            elif e.kind == "predicted":
                assert off < 6 * s.scatter
    # predicted aims are the path where the drone will be when the ball arrives, not where it is
    e = next(e for e in ev if e.kind == "predicted")
    th = e.throws[0]
    assert math.dist(e.aims[0], circle(th.t + th.lead_time)) < 1e-9
    assert math.dist(e.aims[0], circle(th.t)) > 0.15
    with pytest.raises(ValueError, match="shares"):
        T.schedule(1, 1, 0.0, 1.0, circle, T.ThrowSampler(shares=(0, 0, 0, 0)))


# --- reachability ------------------------------------------------------------------------------
def test_ball_path_is_the_parabola_then_rests_on_the_floor():
    th = Throw(t=1.0, start=(0.0, 0.0, 1.0), velocity=(1.0, 0.0, 0.0))
    t_land = math.sqrt(2.0 / G)
    P, live = T.ball_path(th, [0.5, 1.2, 1.0 + t_land + 0.3])
    assert not live[0] and live[1] and not live[2]
    assert P[1] == pytest.approx((0.2, 0.0, 1.0 - 0.5 * G * 0.04))
    assert P[2] == pytest.approx((t_land, 0.0, 0.0), abs=1e-9)
    assert T.landing_time((0, 0, -1), (0, 0, 5)) == 0.0


def test_escape_bound_numbers():
    a = T.lateral_acceleration(math.radians(25.0))
    assert a == pytest.approx(4.574, abs=1e-3)
    assert T.escape_distance(0.2, a) == pytest.approx(0.5 * a * 0.04)
    assert T.escape_distance(-0.1, a) == 0.0


def test_assess_a_straight_throw_needs_time_to_escape():
    target = (0.0, 0.0, 1.0)
    hover = lambda t: target  # noqa: E731

    def throw(T_flight):
        return Throw(t=1.0, start=(3.0, 0.0, 1.0), aim_point=target, lead_time=T_flight)

    a = T.lateral_acceleration(math.radians(25.0))
    slow = T.assess(throw(0.8), hover, 0.1, a, delay=0.067)
    assert slow.d_miss < 0.01 and slow.t_cpa == pytest.approx(1.8, abs=0.003)
    # known at the 3rd sample (1.00, 1.01, 1.02) + 67 ms
    assert slow.t_known == pytest.approx(1.087)
    assert slow.escape == pytest.approx(0.5 * a * (1.8 - 1.087) ** 2, abs=0.01) and slow.avoidable
    fast = T.assess(throw(0.25), hover, 0.1, a, delay=0.067)
    assert fast.escape < 0.1 and not fast.avoidable
    # the same fast ball is avoidable when it misses by 8 cm anyway
    wide = T.assess(Throw(t=1.0, start=(3.0, 0.08, 1.0), aim_point=(0.0, 0.08, 1.0), lead_time=0.25), hover, 0.1,
                    a, delay=0.067)
    assert wide.d_miss == pytest.approx(0.08, abs=1e-3) and wide.avoidable
    # a longer delay makes a throw unavoidable that a short one left escapable
    mid = throw(0.33)
    assert T.assess(mid, hover, 0.1, a, 0.03).avoidable and not T.assess(mid, hover, 0.1, a, 0.15).avoidable


def test_assess_on_the_moving_path_uses_where_the_drone_will_be():
    th = Throw(t=5.0, start=(3.0, 0.0, 1.0), aim_point=circle(5.8), lead_time=0.8)
    r = T.assess(th, circle, 0.1, 4.57, 0.067)
    assert r.d_miss < 0.02 and r.t_cpa == pytest.approx(5.8, abs=0.02)
    v0 = launch_velocity(th.start, th.aim_point, th.lead_time)
    assert v0[2] > 0      # a lob: up first


# --- statistics ----------------------------------------------------------------------------------
def test_recovery_time_definition():
    t = np.arange(0.0, 5.0, 0.01)
    e = np.where((t > 1.0) & (t < 1.6), 0.3, 0.02)
    assert T.recovery_time(t, e, 1.2, 4.0) == pytest.approx(0.4, abs=0.011)
    assert T.recovery_time(t, e, 2.0, 4.0) == 0.0
    e2 = np.where(t > 3.9, 0.3, 0.02)        # bad again at the end: not recovered
    assert T.recovery_time(t, np.maximum(e, e2), 1.2, 4.99) is None
    assert T.recovery_time(t, e, 1.2, 1.7, hold=0.5) is None   # only 0.1 s below before the interval ends
    assert T.recovery_time(t, e, 9.0, 10.0) is None


def test_summary_counts_unavoidable_throws_apart():
    rng = random.Random(3)
    rows = [{"kind": "predicted", "closest": 0.3 + rng.random() * 0.1, "avoidable": True, "recovery": 0.5}
            for _ in range(97)]
    rows += [{"kind": "pair", "closest": 0.05, "avoidable": True, "recovery": None}]
    rows += [{"kind": "predicted", "closest": 0.02, "avoidable": False, "recovery": 1.0} for _ in range(2)]
    s = T.summary(rows, 0.2, 0.1)
    assert (s["throws"], s["avoidable"], s["unavoidable"], s["pairs"]) == (100, 98, 2, 1)
    assert s["avoidable_kept_r_d"] == pytest.approx(97 / 98.0)
    assert s["all_kept_r_d"] == pytest.approx(0.97)
    assert s["unavoidable_kept_r_d"] == 0.0
    assert s["avoidable_closest"]["min"] == pytest.approx(0.05)
    assert s["not_recovered"] == 1 and s["recovery"]["n"] == 99
    assert math.isnan(T.summary([], 0.2, 0.1)["avoidable_kept_r_d"])


# --- the closed loop with several balls ------------------------------------------------------------
def test_closed_loop_avoids_a_pair_and_records_each_balls_predictions():
    pytest.importorskip("casadi")
    from paced5g_control.params import NmpcConfig
    from paced5g_sim.closed_loop import OBSTACLE_COLUMNS, LoopConfig, run

    aim = circle(4.3)
    pair = [Throw(t=3.5, start=(aim[0] + 2.5, aim[1], 1.0), aim_point=aim, lead_time=0.8, ball=0),
            Throw(t=3.5, start=(aim[0], aim[1] - 2.5, 1.2), aim_point=aim, lead_time=0.8, ball=1)]
    r = run(LoopConfig(duration=6.0, settle=3.0, delay_up=0.0335, delay_down=0.0335, throws=pair))
    nc = NmpcConfig()
    assert sorted(r.closest) == [(0, 1), (1, 1)]
    assert all(d > nc.r_s + nc.r_d - 0.03 for d, _t in r.closest.values()), r.closest
    assert not r.metrics["diverged"] and r.metrics["failures"] == 0
    P = r.obstacle_predictions
    assert P.shape[1] == len(OBSTACLE_COLUMNS) and set(P[:, 1].astype(int)) == {0, 1}
    # every active prediction is for where that ball really is then (exact measurements: the filter's own error)
    col = {c: i for i, c in enumerate(OBSTACLE_COLUMNS)}
    for row in P[P[:, col["active"]] > 0.5]:
        th = pair[int(row[col["id"]])]
        truth, flying = T.ball_path(th, [row[col["t_target"]]])
        assert np.linalg.norm(truth[0] - row[col["x"]:col["z"] + 1]) < 0.01
