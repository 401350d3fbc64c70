"""The report on real rosbag files written here with known trajectories and known errors.

Each synthetic run: a reference that holds for HOLD s then moves along a line (or a circle),
ground truth = reference + a known offset, odometry sampled from the truth, predictions that
hit the truth at measurement + tau plus a known offset, a ball passing at a known distance.
"""
import json
import math
import os
import re
import shutil

import numpy as np
import pytest

rosbag = pytest.importorskip("rosbag")
rospy = pytest.importorskip("rospy")
pytest.importorskip("nav_msgs.msg")
msgs = pytest.importorskip("paced5g_msgs.msg")
from geometry_msgs.msg import Twist  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from paced5g_sim.report import cli  # noqa: E402
from paced5g_sim.report import metrics as R  # noqa: E402
from paced5g_sim.report.run import DEFAULT_SETTLE  # noqa: E402

T0 = 1.7e9
HOLD = 2.0  # [s] take-off hold of the reference
SPEED = 0.5  # [m/s]
P0 = np.array([0.0, 1.0, 0.8])
GT_DT, ODOM_DT, CMD_DT = 0.005, 0.01, 1.0 / 30
LINK = {"profile": "default", "down": {"delay_mean": 0.030}, "up": {"delay_mean": 0.032}}


def ref_at(t, shape="line"):
    s = np.maximum(np.asarray(t, dtype=float) - T0 - HOLD, 0.0)
    if shape == "circle":  # radius 1 around the origin, starting at P0
        w = SPEED
        return np.column_stack([np.sin(w * s), np.cos(w * s), np.full_like(s, 0.8)])
    return np.column_stack([SPEED * s, np.full_like(s, 1.0), np.full_like(s, 0.8)])


def bump(t, t_c):
    """Extra y error after a throw's closest approach: 0.3 m decaying with 0.5 s."""
    t = np.asarray(t, dtype=float)
    return np.where(t >= t_c, 0.3 * np.exp(-(t - t_c) / 0.5), 0.0)


class Spec:
    def __init__(self, **kw):
        self.duration = 12.0  # after the hold
        self.offset = np.array([0.0, 0.02, 0.0])
        self.pred_offset = np.array([0.0018, -0.0024, 0.0])
        self.tau = 0.067
        self.predictor = "paper"
        self.shape = "line"
        self.throws = []  # [(t_closest, closest distance)]
        self.fallbacks = {}  # step k -> (mode, health, status): a fallback step's MpcDiagnostics
        self.__dict__.update(kw)

    def truth(self, t):
        p = ref_at(t, self.shape) + self.offset
        for t_c, _ in self.throws:
            p[:, 1] += bump(t, t_c)
        return p


def _stamp(t):
    return rospy.Time.from_sec(float(t))


def _odom(t, p, active=True, child="uav"):
    m = Odometry()
    m.header.stamp, m.header.frame_id, m.child_frame_id = _stamp(t), "world", child
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = p
    m.pose.pose.orientation.w = 1.0
    m.pose.covariance = [0.0 if active else -1.0] + [0.0] * 35
    return m


def ball_at(spec, t):
    """Ball position and active flag: passes 0.3 s either side of each closest approach,
    moving along x at 2 m/s, offset in z by the closest distance from the UAV's truth."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    p = np.full((len(t), 3), [5.0, 5.0, -1.0])
    active = np.zeros(len(t), dtype=bool)
    for t_c, dist in spec.throws:
        sel = np.abs(t - t_c) <= 0.3 + 1e-9
        p[sel] = spec.truth(t[sel]) + np.column_stack([2.0 * (t[sel] - t_c), 0 * t[sel], np.full(sel.sum(), dist)])
        active |= sel
    return p, active


class _Bag:
    """Collects messages and writes them ordered by record time, as ``rosbag record`` does
    (out-of-order writes make rosbag re-read chunks and the tests slow)."""

    def __init__(self, path):
        self.path, self.rows = path, []

    def __enter__(self):
        return self

    def write(self, topic, msg, t):
        self.rows.append((t.to_sec(), len(self.rows), topic, msg, t))

    def __exit__(self, *exc):
        with rosbag.Bag(self.path, "w") as bag:
            for _, _, topic, msg, t in sorted(self.rows, key=lambda r: r[:2]):
                bag.write(topic, msg, t)


def _ground_truth(t, p, ball_p, ball_active):
    m = msgs.SimGroundTruth()
    m.header.stamp = _stamp(t)
    m.position.x, m.position.y, m.position.z = p
    m.orientation.w = 1.0
    m.motor_thrust = [0.066] * 4
    m.obstacle_active = bool(ball_active)
    m.obstacle_position.x, m.obstacle_position.y, m.obstacle_position.z = ball_p
    return m


def _write_onboard(bag, spec, times, gt, uav_topic):
    """Truth at 200 Hz (if ``gt``), UAV and ball odometry at 100 Hz, commands arriving 30 ms late."""
    if gt:
        t_gt = times["gt"]
        for t, p, bp, ba in zip(t_gt, spec.truth(t_gt), *ball_at(spec, t_gt)):
            bag.write("/sim/ground_truth", _ground_truth(t, p, bp, ba), _stamp(t))
    t_od = times["od"]
    for t, p, bp, ba in zip(t_od, spec.truth(t_od), *ball_at(spec, t_od)):
        bag.write(uav_topic, _odom(t, p), _stamp(t))
        bag.write("/obstacle/odometry", _odom(t, bp, ba, "obstacle"), _stamp(t))
    for k, t in enumerate(times["cmd"]):
        if k % 50 == 7:  # every 50th command lost on the way down
            continue
        c = msgs.ControlStamped(seq=k + 1, thrust=0.27, mode=0 if spec.tau else 3)
        c.header.stamp = _stamp(t)
        bag.write("/cmd_stamped", c, _stamp(t + 0.03))
        tw = Twist()
        tw.linear.z = 36300
        bag.write("/cmd_vel", tw, _stamp(t + 0.03))


def _write_edge_step(bag, spec, k, t):
    """One 30 Hz step on the edge: reference, command (and its loop-back), delay, MPC diagnostics."""
    h = msgs.ReferenceHorizon(dt=CMD_DT, shape=spec.shape)
    h.header.stamp = _stamp(t)
    for q in ref_at(t + CMD_DT * np.arange(3), spec.shape):
        pt = msgs.ReferencePoint()
        pt.position.x, pt.position.y, pt.position.z = q
        h.points.append(pt)
    bag.write("/reference", h, _stamp(t))
    c = msgs.ControlStamped(seq=k + 1, thrust=0.27, mode=0 if spec.tau else 3)
    c.header.stamp = _stamp(t)
    bag.write("/cmd_stamped", c, _stamp(t + 0.004))
    if k % 50 != 7:
        bag.write("/cmd_old", c, _stamp(t + 0.067))
    tau_new = 0.067 + 0.005 * math.sin(k)
    d = msgs.DelayEstimate(tau_new=tau_new, tau_hat=0.067, samples=k + 1, method="cumulative", changes=k // 100,
                           clock_synced=k >= 30, clock_offset=-0.2 + 1e-4 * k if k >= 30 else 0.0,
                           clock_offset_error=0.031 if k >= 30 else 0.0)
    d.header.stamp = _stamp(t + tau_new)
    bag.write("/delay", d, d.header.stamp)
    # solve times 2..6 ms; the step at k == 200 (6.7 s, inside the window) missed its deadline
    g = msgs.MpcDiagnostics(seq=k + 1, solver="rti_hpipm", success=True, mode=c.mode,
                            solve_time=0.002 + 0.001 * (k % 5), deadline_missed=(k == 200),
                            min_obstacle_distance=float("inf"))
    if k in spec.fallbacks:   # no answer: no solver, no solve time (as the mpc node leaves them)
        g.mode, g.health, g.status = spec.fallbacks[k]
        g.solver, g.success, g.solve_time = "", False, 0.0
    g.header.stamp = _stamp(t)
    bag.write("/mpc/diagnostics", g, _stamp(t + 0.005))


def _write_edge(bag, spec, times, uav_topic):
    """The edge's 30 Hz steps, and odometry arriving 30 ms late with its prediction 1 ms later."""
    for k, t in enumerate(times["cmd"]):
        _write_edge_step(bag, spec, k, t)
    t_od = times["od"]
    for t, p in zip(t_od, spec.truth(t_od)):
        t_rx = t + 0.03
        bag.write(uav_topic, _odom(t, p), _stamp(t_rx))
        ps = msgs.PredictedState(tau=spec.tau, active=True, predictor=spec.predictor)
        ps.header.stamp = ps.measurement_received = _stamp(t_rx)
        ps.measurement_stamp = _stamp(t)
        ps.position.x, ps.position.y, ps.position.z = spec.truth([t + spec.tau])[0] + spec.pred_offset
        bag.write("/uav/predicted_state", ps, _stamp(t_rx + 0.001))


def write_run(path, spec, edge=True, onboard=True, gt=True, link=True, meta=None, uav_topic="/uav/odometry"):
    os.makedirs(path, exist_ok=True)
    times = {key: T0 + np.arange(0.0, HOLD + spec.duration, dt) for key, dt in (("gt", GT_DT), ("od", ODOM_DT), ("cmd", CMD_DT))}
    if onboard:
        with _Bag(os.path.join(path, "onboard.bag")) as bag:
            _write_onboard(bag, spec, times, gt, uav_topic)
    if edge:
        with _Bag(os.path.join(path, "edge.bag")) as bag:
            _write_edge(bag, spec, times, uav_topic)
    if link:
        with open(os.path.join(path, "link.json"), "w") as f:
            json.dump(LINK, f)
    if meta is not None:
        with open(os.path.join(path, "run.yaml"), "w") as f:
            for k, v in meta.items():
                f.write("%s: %s\n" % (k, json.dumps(v)))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    out = {}
    out["with"] = str(root / "s1_with")
    write_run(out["with"], Spec())
    out["without"] = str(root / "s1_without")
    write_run(out["without"], Spec(offset=np.array([0.05, 0.30, -0.02]), tau=0.0, predictor="none"))
    out["obstacle"] = str(root / "s2")
    # throw 1 passes 0.30 m away (clear of r_s + r_d = 0.25), throw 2 at 0.08 m (inside r_d = 0.10)
    write_run(out["obstacle"], Spec(throws=[(T0 + HOLD + 4.0, 0.30), (T0 + HOLD + 8.0, 0.08)]),
              meta={"name": "s2", "r_s": 0.15, "r_d": 0.10, "live_wall_time": T0,  # the mission runner's layout
                    "spec": {"scenario": "scenario2", "compensation": True, "link_profile": "default", "r_s": None,
                             "solver": ""}})
    return out


def test_tracking_rms_is_the_known_offset_after_hold_and_settle(runs):
    run = R.load_run(runs["with"])
    assert run.hold_end() == pytest.approx(T0 + HOLD, abs=1e-6)
    w = run.window()
    assert w[0] == pytest.approx(T0 + HOLD + DEFAULT_SETTLE, abs=1e-6)
    r = R.tracking_rms(run)
    assert r["y"] == pytest.approx(0.02, abs=1e-6)
    assert r["x"] == pytest.approx(0.0, abs=1e-6) and r["z"] == pytest.approx(0.0, abs=1e-6)
    assert r["euc"] == pytest.approx(0.02, abs=1e-6)
    assert r["actual"] == "sim/ground_truth"
    # 10 s of 200 Hz truth inside the window (the reference ends one sample early)
    assert abs(r["n"] - 10.0 / GT_DT) <= 8


def test_tracking_rms_of_the_uncompensated_run_and_its_detection(runs):
    run = R.load_run(runs["without"])
    assert run.compensation is False and run.kind == "without" and run.predictor == "none"
    r = R.tracking_rms(run)
    assert (r["x"], r["y"], r["z"]) == pytest.approx((0.05, 0.30, 0.02), abs=1e-6)
    assert r["euc"] == pytest.approx(math.sqrt(0.05 ** 2 + 0.30 ** 2 + 0.02 ** 2), abs=1e-6)
    assert R.load_run(runs["with"]).kind == "with"


def test_explicit_window_overrides_inference(runs):
    run = R.load_run(runs["obstacle"])
    t_c = T0 + HOLD + 4.0
    quiet = R.tracking_rms(run, (T0 + HOLD + 1.0, T0 + HOLD + 3.5))
    assert quiet["euc"] == pytest.approx(0.02, abs=1e-6)
    noisy = R.tracking_rms(run, (t_c, t_c + 1.0))
    assert noisy["euc"] > 0.1


def test_run_yaml_window_is_used(runs):
    bags = [("edge", os.path.join(runs["obstacle"], "edge.bag")), ("onboard", os.path.join(runs["obstacle"], "onboard.bag"))]
    t_c = T0 + HOLD + 4.0
    run = R.Run(bags, meta={"eval_start": t_c, "eval_end": t_c + 0.5})
    assert run.window() == (t_c, t_c + 0.5)
    r = R.tracking_rms(run)
    # |e| = 0.02 + 0.3 exp(-s / 0.5) over 0.5 s: RMS from the closed form
    s = np.arange(0.0, 0.5 + 1e-9, GT_DT)
    assert r["euc"] == pytest.approx(np.sqrt(np.mean((0.02 + 0.3 * np.exp(-s / 0.5)) ** 2)), rel=1e-6)
    assert run.link is None and run.kind == "obstacle"  # no link.json given, ball seen in the truth


def test_tracking_on_a_circle_within_interpolation_error(tmp_path):
    write_run(str(tmp_path), Spec(shape="circle", duration=6.0))
    r = R.tracking_rms(str(tmp_path))
    # points[0] at 30 Hz interpolated linearly: chord error <= (v dt)^2 / 8r = 35 um
    assert r["y"] == pytest.approx(0.02, abs=1e-4)
    assert r["x"] < 1e-4 and r["euc"] == pytest.approx(0.02, abs=1e-4)


def test_estimation_rms_is_the_known_prediction_offset(runs):
    r = R.estimation_rms(runs["with"])
    assert r["x"] == pytest.approx(0.0018, abs=1e-6) and r["y"] == pytest.approx(0.0024, abs=1e-6)
    assert r["z"] == pytest.approx(0.0, abs=1e-6) and r["euc"] == pytest.approx(0.003, abs=1e-6)
    assert abs(r["n"] - 10.0 / ODOM_DT) <= 8


def test_obstacle_distances_per_throw_and_recovery(runs):
    run = R.load_run(runs["obstacle"])
    assert run.scenario == 2 and run.kind == "obstacle" and run.radii == (0.15, 0.10)
    dmin, per = R.obstacle_min_distance(run)
    assert len(per) == 2
    assert per[0]["min_distance"] == pytest.approx(0.30, abs=1e-6)
    assert per[1]["min_distance"] == pytest.approx(0.08, abs=1e-6) and dmin == per[1]["min_distance"]
    assert per[0]["t_min"] == pytest.approx(T0 + HOLD + 4.0, abs=1e-6)
    assert per[0]["launch"] == pytest.approx(T0 + HOLD + 3.7, abs=GT_DT)
    # error 0.02 + 0.3 exp(-s / 0.5) falls below 0.10 m after 0.5 ln(0.3 / 0.08) s
    expect = 0.5 * math.log(0.3 / 0.08)
    rec = R.recovery_time(run)
    assert rec == [pytest.approx(expect, abs=GT_DT + 1e-6)] * 2
    assert R.recovery_time(run, since="launch")[0] == pytest.approx(expect + 0.3, abs=GT_DT + 1e-6)
    # the obstacle's prediction is not recorded in this run
    assert R.estimation_rms(run, which="obstacle") is None


def test_delay_rate_and_solver_summaries(runs):
    run = R.load_run(runs["with"])  # read once, shared by the calls below
    d = R.delay_summary(run)
    assert d["link"]["closed_loop"] == pytest.approx(0.062)
    assert d["tau_hat_rel_error"] == pytest.approx(0.067 / 0.062 - 1.0)
    # the edge's own share: commands recorded 4 ms after their stamps
    assert d["edge_share"] == pytest.approx(0.004, abs=1e-6)
    assert d["tau_hat_rel_error_closed_loop"] == pytest.approx(0.067 / 0.066 - 1.0, abs=1e-4)
    assert d["tau_new"]["mean"] == pytest.approx(0.067, abs=0.001)
    # the onboard clock offset counts only once synced (the first 30 samples had none)
    n = d["samples"]
    co = d["clock_offset"]
    assert co["min"] == pytest.approx(-0.2 + 30e-4) and co["final"] == pytest.approx(-0.2 + 1e-4 * (n - 1))
    assert co["synced_share"] == pytest.approx((n - 30) / n) and co["error"] == pytest.approx(0.031)
    assert d["changes"] == (n - 1) // 100
    c = R.command_rate(run)
    assert c["edge"]["mean"] == pytest.approx(30.0, rel=1e-3)
    assert c["lost_down"] == pytest.approx(1 / 50, abs=0.005) and c["lost_loopback"] == pytest.approx(1 / 50, abs=0.005)
    s = R.solver_summary(run)
    assert s["solve_time"]["p50"] == pytest.approx(0.004) and s["solve_time"]["max"] == pytest.approx(0.006)
    assert s["deadline_missed"] == 1 and s["steps"] == pytest.approx(300, abs=2)
    assert s["solver"] == "rti_hpipm" and s["modes"] == {"optimal": s["steps"]}
    lat = R.edge_latency(run)
    # command recorded 4 ms after its stamp; the newest prediction arrived at most 10 ms earlier
    assert 0.004 <= lat["p50"] <= 0.0145 and lat["max"] <= 0.0145


def _png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n" and os.path.getsize(path) > 5000


def test_report_command_writes_table_targets_and_figures(runs, tmp_path):
    out = str(tmp_path / "rep")
    assert cli.main([runs["with"], runs["without"], runs["obstacle"], "--out", out]) == 0
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    for paper in ("4.46", "3.75", "5.70", "6.45", "32.99", "33.55", "0.49", "0.69"):
        assert "| %s |" % paper in md
    assert "| with estimator | ours: s1_with | 0.00 | 2.00 | 0.00 | 2.00 | 2.00 |" in md
    assert re.search(r"- onboard clock offset \(onboard - edge, from the loop-backs\): -1\d\d\.\d ms at the end "
                     r"\(\+- 31\.0 ms\)", md)
    assert "| estimation error | ours: s1_with | 0.18 | 0.24 | 0.00 | 0.30 | 0.30 |" in md
    assert "| without estimator | ours: s1_without | 5.00 | 30.00 | 2.00 | 30.48 |" in md
    assert "| Euclidean RMS with estimator <= 2.0 cm (paper 5.70) | 2.00 cm | yes |" in md
    assert "| estimation error RMS <= 0.5 cm (paper 0.69) | 0.30 cm | yes |" in md
    assert "| without estimator >= 5x worse (paper 5.9x) | 15.2x | yes |" in md
    assert "s2 throw 2: min UAV-ball distance >= r_d = 0.10 m | 8.0 cm | **no** |" in md
    assert "s2 throw 1: min UAV-ball distance >= r_d = 0.10 m | 30.0 cm | yes |" in md
    figs = ["fig3_delay_s1_with.png", "fig4_tracking_error.png", "fig5_trajectories.png", "fig6_estimation_error.png",
            "fig7_obstacle.png", "solver_time.png", "obstacle_distance_s2.png"]
    for name in figs:
        assert _png(os.path.join(out, name)), name
        assert "](%s)" % name in md
    with open(os.path.join(out, "metrics.json")) as f:
        metrics = json.load(f)
    assert metrics["runs"]["s1_with"]["tracking"]["y"] == pytest.approx(0.02, abs=1e-6)
    assert len(metrics["runs"]["s2"]["throws"]) == 2


def test_runs_of_two_link_profiles_get_one_table_each_and_a_comparison(runs, tmp_path):
    cloud = str(tmp_path / "cloud_with")
    write_run(cloud, Spec(offset=np.array([0.0, 0.06, 0.0])), meta={"link_profile": "cloud"})
    out = str(tmp_path / "rep")
    assert cli.main([runs["with"], runs["without"], cloud, "--out", out, "--no-figures"]) == 0
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    assert "## Table II: position tracking, link profile default" in md
    assert "## Table II: position tracking, link profile cloud" in md
    assert "| default | 67.0 | 62.0 | 2.00 | 30.48 | 15.2x | 0.30 |" in md
    assert "| cloud | 67.0 | 62.0 | 6.00 | n/a | n/a | 0.30 |" in md
    assert not [f for f in os.listdir(out) if f.endswith(".png")]


def test_real_flight_bags_without_ground_truth_and_with_a_namespace(tmp_path):
    """Edge bag only, topics under /cf1: odometry stands in for the truth, and the report says so."""
    run_dir = str(tmp_path / "flight")
    write_run(run_dir, Spec(), onboard=False, link=False, uav_topic="/cf1/uav/odometry")
    r = R.tracking_rms(run_dir)
    assert r["actual"].startswith("edge uav/odometry")
    assert r["y"] == pytest.approx(0.02, abs=1e-6)
    e = R.estimation_rms(run_dir)
    assert e["euc"] == pytest.approx(0.003, abs=1e-6)
    out = str(tmp_path / "rep")
    assert cli.main(["--edge-bag", os.path.join(run_dir, "edge.bag"), "--name", "flight", "--out", out, "--no-figures"]) == 0
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    assert "ground truth: not recorded, edge uav/odometry" in md
    assert "link's true delay: no link.json" in md
    assert "| with estimator | ours: flight | 0.00 | 2.00 |" in md


def test_missing_topics_and_a_broken_bag_still_give_a_report(tmp_path):
    bare = str(tmp_path / "bare")
    os.makedirs(bare)
    with rosbag.Bag(os.path.join(bare, "onboard.bag"), "w") as bag:
        bag.write("/cmd_vel", Twist(), _stamp(T0))
    broken = str(tmp_path / "broken")
    os.makedirs(broken)
    with open(os.path.join(broken, "edge.bag"), "wb") as f:
        f.write(b"#ROSBAG V2.0\nthis is not a bag")
    with open(os.path.join(broken, "run.yaml"), "w") as f:
        f.write("[not, a, mapping]\n")
    with open(os.path.join(broken, "onboard.bag.active"), "wb") as f:
        f.write(b"#ROSBAG V2.0\n")
    with open(os.path.join(bare, "run.yaml"), "w") as f:
        f.write("eval_start: soon\nsettle: .nan\nr_d: 0.1\n")
    out = str(tmp_path / "rep")
    assert cli.main([bare, broken, "--out", out]) == 0
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    assert "bare: tracking error: no /reference" in md
    assert "bare: actual position: no sim/ground_truth and no uav/odometry" in md
    assert "broken: cannot read" in md and "run.yaml" in md
    assert "onboard.bag.active: the recording was not closed" in md
    assert "bare: run.yaml: eval_start = 'soon' is not a number; ignored" in md
    assert "bare: run.yaml: settle = nan is not a number; ignored" in md
    assert "| with estimator | paper (hardware) | 4.46 |" in md
    assert R.tracking_rms(bare) is None and R.obstacle_min_distance(bare) == (None, [])
    assert R.recovery_time(bare) == [] and R.solver_summary(bare) is None


MONO = T0 - 1000.0   # the trace marks' clock (time.monotonic) runs this far behind the stamps' wall clock


def write_trace(run_dir, times, e2e):
    """Timing marks as the edge nodes write them (paced5g_msgs.trace): for every command k, the
    odometry behind it (stamped 40 ms before the command, received 30 ms after its stamp), the mpc's
    step at the command's stamp, and the tunnel's send ``e2e(k)`` seconds after the odometry's receipt."""
    from paced5g_msgs import trace

    d = os.path.join(run_dir, "trace")
    os.makedirs(d)
    tunnel, mpc = (trace.Tracer(os.path.join(d, name), period=60.0) for name in ("udp_tunnel-11.csv", "mpc-12.csv"))
    for k, t in enumerate(times):
        odom, cmd = trace.stamp_ns(t - 0.040), trace.stamp_ns(t)
        rx = t - 0.010 - MONO
        tunnel.mark("odom_rx", odom, 0, rx)
        mpc.mark("step", cmd, odom, t - MONO)
        tunnel.mark("cmd_out", cmd, 0, rx + e2e(k))
    tunnel.close()
    mpc.close()


def test_fallbacks_edge_cpu_and_the_trace_latency_of_a_run(tmp_path):
    """Three fallback steps inside the window (two of them by their health alone or by an unknown
    status), one before it; the edge's CPU from run.yaml; the latency from the timing marks."""
    run_dir = str(tmp_path / "loop")
    fallbacks = {30: (1, 1, "optimizer_timeout"),     # 1 s: before the window (hold 2 s + settle 2 s)
                 150: (1, 1, "optimizer_timeout"), 151: (1, 1, "optimizer_busy"),
                 240: (0, 2, "state_stale"), 241: (2, 2, "new_reason")}
    resources = [{"process": "edge/mpc", "cpu_percent": 20.0}, {"process": "edge/optimizer", "cpu_percent": 16.5},
                 {"process": "roscore_edge/rosmaster", "cpu_percent": 3.0},
                 {"process": "onboard/crazyflie_sim", "cpu_percent": 40.0}]
    machine = {"cpu_percent": 120.0, "steal_percent": 2.0, "cores": 2}   # 40.5 % besides the run's 79.5 %
    write_run(run_dir, Spec(fallbacks=fallbacks), meta={"resources": resources, "machine": machine})
    cmd_times = T0 + np.arange(0.0, HOLD + 12.0, CMD_DT)
    # 5..9 ms for every command, and 25 ms for every 20th: p50 7 ms, p99 25 ms
    write_trace(run_dir, cmd_times, lambda k: 0.025 if k % 20 == 0 else 0.005 + 0.001 * (k % 5))
    run = R.load_run(run_dir)
    fb = R.fallback_summary(run)
    steps = R.solver_summary(run)["steps"]
    assert fb["steps"] == steps and fb["fallback"] == 4 and fb["share"] == pytest.approx(4 / steps)
    assert dict(fb["causes"]) == {"timeout": 1, "busy": 1, "stale": 1, "other: new_reason": 1}
    cpu = R.edge_cpu(run)
    assert cpu["edge"] == pytest.approx(36.5) and cpu["master"] == pytest.approx(3.0)
    tr = R.trace_latency(run)
    lo, hi = run.window()
    inside = int(np.sum((cmd_times >= lo - 1e-6) & (cmd_times <= hi + 1e-6)))
    assert abs(tr["steps"] - inside) <= 1 and tr["end_to_end"]["n"] == tr["steps"]
    assert tr["end_to_end"]["p50"] == pytest.approx(0.007, abs=1e-6)
    assert tr["end_to_end"]["max"] == pytest.approx(0.025, abs=1e-6)
    assert tr["hops"]["end_to_end"]["count"] == tr["steps"] and tr["hops"]["solver"]["count"] == 0  # not marked
    lat = R.odom_to_command(run)
    assert lat["kind"] == "trace" and lat["p50"] == tr["end_to_end"]["p50"]
    out = str(tmp_path / "rep")
    assert cli.main([run_dir, "--out", out, "--no-figures"]) == 0
    with open(os.path.join(out, "report.md")) as f:
        md = f.read()
    assert steps == pytest.approx(300, abs=2)   # 10 s of 30 Hz steps: 4 fallbacks are 1.3 %
    assert ("| loop: fallback steps < 1%% (mode not solved or health not OPTIMAL) | 4 of %d (%.2f%%): timeout 1, busy 1, "
            "stale 1, failure 0, other: new_reason 1 | **no** |" % (steps, 400.0 / steps) in md)
    assert "| loop: edge stack CPU <= 35 % of one core (edge graph's processes, roscore apart) | 36.5 % (roscore 3.0 %) " \
           "| **no** |" in md
    # p99 of the marks: 25 ms > 20 ms
    assert re.search(r"\| loop: odometry-to-command at the edge p50 <= 10 ms, p99 <= 20 ms \(from trace marks, edge tunnel "
                     r"odom_rx -> cmd_out\) \| 7\.0 ms / 25\.0 ms \| \*\*no\*\* \|", md)
    assert "| loop | 36.5 | 3.0 | 0 | 79.5 | 40.5 | 2.0 | onboard/crazyflie_sim 40%, edge/mpc 20%" in md
    assert "| end_to_end | 7.00 |" in md and "| solver | n/a | n/a | n/a | 0 |" in md
    # without the marks the bag approximation stands in
    shutil.rmtree(os.path.join(run_dir, "trace"))
    assert R.trace_latency(run_dir) is None and R.odom_to_command(run_dir)["kind"] == "bag"
