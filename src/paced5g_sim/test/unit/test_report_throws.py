"""The report's per-ball throw metrics (issue 17) on real rosbag files written here: a pair of
balls passing a hovering UAV at known distances, and obstacle predictions with known errors."""
import json
import os

import numpy as np
import pytest

rosbag = pytest.importorskip("rosbag")
rospy = pytest.importorskip("rospy")
msgs = pytest.importorskip("paced5g_msgs.msg")
pytest.importorskip("paced5g_msgs.msg._PredictedObstacles")

from paced5g_sim.report import cli  # noqa: E402
from paced5g_sim.report import metrics as R  # noqa: E402

T0 = 1.7e9
UAV = np.array([0.0, 1.0, 0.8])
T_C = T0 + 5.0                      # both balls' closest approach
HALF = 0.3                          # each ball is active T_C +- HALF
DIST = {0: 0.25, 1: 0.40}           # closest approach per ball [m]
TAU = 0.05
FIRST_ERR, LATER_ERR = 0.30, 0.004  # prediction error of samples 1-2 and from the 3rd on [m]


def ball(i, t):
    """Ball i at t: ball 0 along +x at 2 m/s, 0.25 m above the UAV; ball 1 along +y, 0.40 m below;
    frozen where it was last once its flight is over (as the simulator leaves a landed ball)."""
    s = np.clip(t - T_C, -HALF, HALF)
    if i == 0:
        return UAV + [2.0 * s, 0.0, DIST[0]]
    return UAV + [0.0, 2.0 * s, -DIST[1]]


def _t(t):
    return rospy.Time.from_sec(float(t))


def write(path):
    os.makedirs(path)
    rows = []
    for t in T0 + np.arange(0.0, 8.0, 0.005):
        m = msgs.SimGroundTruth()
        m.header.stamp = _t(t)
        m.position.x, m.position.y, m.position.z = UAV
        m.orientation.w = 1.0
        live = [bool(abs(t - T_C) <= HALF + 1e-9) for i in (0, 1)]
        m.obstacle_active = live[0]
        m.obstacle_position.x, m.obstacle_position.y, m.obstacle_position.z = ball(0, t)
        m.obstacles_active = live
        m.obstacles_position = list(ball(0, t)) + list(ball(1, t))
        rows.append(("onboard", "/sim/ground_truth", m, t))
    for k, t in enumerate(T_C - HALF + np.arange(0.0, 2 * HALF + 1e-9, 0.01)):
        po = msgs.PredictedObstacles()
        po.header.stamp = _t(t)
        for i in (0, 1):
            o = msgs.PredictedObstacle(id=i, samples=k + 1)
            first = k < 2
            target = t + TAU
            flying = ball(i, T_C) + (np.array([2.0, 0, 0]) if i == 0 else np.array([0, 2.0, 0])) * (target - T_C)
            o.state.position.x, o.state.position.y, o.state.position.z = flying + [
                FIRST_ERR if first else 0.0, 0.0 if first else LATER_ERR, 0.0]
            o.state.measurement_stamp, o.state.tau = _t(t), TAU
            o.state.active = not first
            o.track = "tentative" if first else "confirmed"
            o.position_sigma = 0.1 if first else 0.002
            po.obstacles.append(o)
        rows.append(("edge", "/obstacles/predicted_state", po, t))
    for role in ("edge", "onboard"):
        with rosbag.Bag(os.path.join(path, role + ".bag"), "w") as bag:
            for _, topic, m, t in sorted((r for r in rows if r[0] == role), key=lambda r: r[3]):
                bag.write(topic, m, _t(t))
    with open(os.path.join(path, "run.yaml"), "w") as f:
        f.write("name: pair\nscenario: 2\nr_s: 0.2\nr_d: 0.1\n")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    p = str(tmp_path_factory.mktemp("throws") / "pair")
    write(p)
    return p


def test_a_pair_is_one_throw_with_each_balls_closest_approach(run_dir):
    run = R.load_run(run_dir)
    assert sorted(run.ball_tracks()) == [0, 1]
    per = R.throws(run)
    assert len(per) == 1 and per[0]["min_distance"] == pytest.approx(DIST[0], abs=1e-6)
    (balls,) = R.throw_balls(run)
    assert [b["id"] for b in balls] == [0, 1]
    for b in balls:
        assert b["min_distance"] == pytest.approx(DIST[b["id"]], abs=1e-6)
        assert b["t_min"] == pytest.approx(T_C, abs=0.006)


def test_prediction_errors_from_the_third_sample_and_of_active_ones(run_dir):
    run = R.load_run(run_dir)
    P = R.obstacle_predictions(run)
    assert len(P["t"]) == 2 * 61
    first = P["samples"] < 3
    assert np.allclose(P["error"][first], FIRST_ERR, atol=1e-6)
    (balls,) = R.throw_balls(run, P)
    for b in balls:
        pr = b["prediction"]
        assert pr["from_3rd"]["p95"] == pytest.approx(LATER_ERR, abs=1e-6)
        assert pr["from_3rd"]["max"] == pytest.approx(LATER_ERR, abs=1e-6)
        # the last 5 predictions are for instants after the ball's flight: it rests, they fly on
        assert 2.0 * TAU - 1e-3 < pr["active_max"] < 2.0 * TAU + LATER_ERR + 1e-3
        t, e, a = b["series"]
        assert len(t) == 61 and a.sum() == 59


def test_the_report_prints_per_ball_numbers_and_a_batch(run_dir, tmp_path):
    batch = tmp_path / "batch.json"
    stats = {"throws": 300, "pairs": 60, "unavoidable": 4, "avoidable_kept_r_d": 0.995,
             "avoidable_kept_r_s_r_d": 0.9, "avoidable_closest": {"min": 0.05, "p1": 0.1, "p5": 0.2, "p50": 0.33},
             "recovery": {"p50": 0.5, "p95": 1.2, "max": 1.9}, "not_recovered": 0,
             "pred_from_3rd": {"p50": 0.001, "p95": 0.004, "max": 0.02}, "pred_active": {"max": 0.03}}
    batch.write_text(json.dumps({"67": {"stats": stats, "rows": []}, "150": {"stats": stats, "rows": []}}))
    out = str(tmp_path / "report")
    assert cli.main([run_dir, "--out", out, "--batch", str(batch)]) == 0
    md = open(os.path.join(out, "report.md")).read()
    assert "| 0: 25.0, 1: 40.0 |" in md
    assert "0: 0.40 / 0.40 / 0.40, 1: 0.40 / 0.40 / 0.40" in md
    assert "## Throw batch (bench_throws.py)" in md and "| avoidable kept >= r_d | 99.5 % | 99.5 % |" in md
    assert os.path.exists(os.path.join(out, "obstacle_prediction_pair.png"))
    m = json.load(open(os.path.join(out, "metrics.json")))
    assert m["throw_batch"]["67"]["throws"] == 300
    assert m["runs"]["pair"]["throws"][0]["balls"][1]["min_distance"] == pytest.approx(0.4, abs=1e-6)
