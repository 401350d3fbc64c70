"""The metrics of one run: what the report prints and the integration tests check on bags.

Every function takes a run directory (read on each call) or a loaded :class:`Run` (read
once: load it with :func:`load_run`, re-exported here, and pass it on). Distances in metres,
times in seconds; a ``window`` is ``(t_start, t_end)`` in absolute stamps, by default the
run's evaluation window (:meth:`Run.window`).
"""
from __future__ import annotations

import collections

import numpy as np

from paced5g_msgs.modes import MODE_NAMES
from paced5g_sim.report import loop as L
from paced5g_sim.report import timeseries as T
from paced5g_sim.report.link import link_delays
from paced5g_sim.report.run import RECOVERY_TOL, Run, load_run, most_common

__all__ = ["Run", "load_run", "tracking_series", "tracking_rms", "estimation_series", "estimation_rms",
           "obstacle_distance_series", "throws", "obstacle_min_distance", "recovery_time", "delay_summary",
           "command_rate", "solver_summary", "fallback_summary", "edge_latency", "trace_latency", "odom_to_command",
           "edge_cpu", "machine_load", "node_counters", "obstacle_predictions", "throw_balls"]


def _as_run(run):
    return run if isinstance(run, Run) else load_run(run)


def _window(run, window):
    return run.window() if window is None else tuple(window)


def tracking_series(run, window=None):
    """(t, e) actual minus reference [m] inside ``window`` (default: the run's), or None."""
    run = _as_run(run)
    ref, act = run.get("reference"), run.actual()
    if ref is None or act is None:
        return None
    return T.tracking_error(act[0], act[1], ref["t"], ref["p"], _window(run, window) if window is not False else None)


def disturbance_summary(run, window=None):
    """The observer's bias over the evaluation window: {"mean": [d_x, d_y, d_z], "std": [...],
    "frozen_share", "n"} [m/s^2], or None without it in the bags."""
    run = _as_run(run)
    ps = run.get("uav/predicted_state")
    if ps is None or "d" not in ps:
        return None
    d = np.asarray(ps["d"], dtype=float).reshape(-1, 3)
    lo, hi = _window(run, window)
    t = np.asarray(ps["t"], dtype=float)
    sel = np.all(np.isfinite(d), axis=1) & (t >= (lo if lo is not None else -np.inf)) & \
        (t <= (hi if hi is not None else np.inf))
    if not sel.any():
        return None
    states = [s for s, k in zip(ps.get("disturbance_state", []), sel) if k]
    return {"mean": d[sel].mean(axis=0).tolist(), "std": d[sel].std(axis=0).tolist(), "n": int(sel.sum()),
            "frozen_share": float(np.mean([s == "frozen" for s in states])) if states else 0.0}


def tracking_rms(run, window=None):
    """RMS tracking error {"x","y","z","euc","mean_euc","max_euc","n"} [m], "actual" source and
    the window used; None without reference or actual position.
    """
    run = _as_run(run)
    w = _window(run, window)
    ts = tracking_series(run, w)
    if ts is None:
        return None
    res = T.rms_xyz(ts[1])
    if res is not None:
        res.update(window=w, actual=run.actual()[2])
    return res


def estimation_series(run, window=None, which="uav"):
    """(t_target, e) predicted minus true at measurement_stamp + tau [m], or None."""
    run = _as_run(run)
    ps = run.get("%s/predicted_state" % which)
    if ps is None:
        return None
    w = _window(run, window) if window is not False else None
    if which == "uav":
        act = run.actual()
        if act is None:
            return None
        t_true, p_true, active = act[0], act[1], ps["active"] > 0.5
    else:
        track = run.obstacle_track()
        if track is None:
            return None
        t_true, p_true = track[0][track[3]], track[2][track[3]]
        active = ps["active"] > 0.5
    return T.estimation_error(ps["t_meas"], ps["tau"], ps["p"], t_true, p_true, active, w)


def estimation_rms(run, window=None, which="uav"):
    """RMS estimation error (as :func:`tracking_rms`) of the UAV's or the obstacle's prediction."""
    run = _as_run(run)
    w = _window(run, window)
    es = estimation_series(run, w, which)
    if es is None:
        return None
    res = T.rms_xyz(es[1])
    if res is not None:
        res.update(window=w, actual=run.actual()[2] if which == "uav" else run.obstacle_track()[4])
    return res


def obstacle_distance_series(run):
    """(t, d) UAV-ball centre distance [m] while the ball is active, or None."""
    track = _as_run(run).obstacle_track()
    if track is None:
        return None
    t, p_uav, p_ball, active, _ = track
    d = np.linalg.norm(np.asarray(p_uav) - np.asarray(p_ball), axis=1)
    ok = active & np.isfinite(d)
    return t[ok], d[ok]


def throws(run):
    """Per throw: {"launch", "end", "min_distance" [m], "t_min"} (times absolute [s])."""
    run = _as_run(run)
    track = run.obstacle_track()
    if track is None:
        return []
    t, _, _, active, _ = track
    dist = obstacle_distance_series(run)
    out = []
    for a, b in T.intervals(t, active):
        d, tm = T.closest_approach(dist[0], dist[1], (a, b))
        out.append({"launch": a, "end": b, "min_distance": d, "t_min": tm})
    return out


def obstacle_predictions(run):
    """Every ball prediction on obstacles/predicted_state, judged against that ball's ground truth
    at the instant it is for (``t_meas + tau``): arrays ``t`` (published), ``id``, ``t_target``, ``p``
    (n, 3), ``active``, ``samples``, ``sigma``, ``ended``, ``error`` [m] (NaN where the ball's truth is
    unknown) and ``in_flight`` (the ball active at ``t_target``; after its flight the truth is where it
    was last, on the floor, so a prediction flying on is an error). None without the topic."""
    run = _as_run(run)
    po = run.get("obstacles/predicted_state")
    rows = [(t,) + tuple(o) for t, obs in zip(po["t"], po["obstacles"]) for o in obs] if po is not None else []
    if not rows:
        return None
    t, ids, t_meas, tau = (np.array([r[k] for r in rows], dtype=float) for k in range(4))
    out = {"t": t, "id": ids.astype(int), "t_target": t_meas + tau,
           "p": np.array([r[4:7] for r in rows], dtype=float).reshape(-1, 3),
           "active": np.array([bool(r[7]) for r in rows]), "samples": np.array([r[8] for r in rows], dtype=int),
           "sigma": np.array([r[9] for r in rows], dtype=float), "ended": np.array([r[10] == "ended" for r in rows])}
    out["error"] = np.full(len(rows), np.nan)
    out["in_flight"] = np.zeros(len(rows), dtype=bool)
    for i, (tb, pb, ab) in run.ball_tracks().items():
        m = out["id"] == i
        truth = T.interp(out["t_target"][m], tb, pb)
        out["error"][m] = np.linalg.norm(out["p"][m] - truth, axis=1)
        out["in_flight"][m] = T.interp(out["t_target"][m], tb, ab.astype(float)) > 0.999
    return out


def prediction_stats(preds, sel):
    """Error summary of the predictions ``sel`` (a mask) [m]: from each track's 3rd sample while the
    ball flies (p50 / p95 / max), and the largest error of an active one."""
    first3 = sel & (preds["samples"] >= 3) & ~preds["ended"] & preds["in_flight"]
    act = sel & preds["active"]
    return {"from_3rd": T.percentiles(preds["error"][first3], (50, 95)),
            "active_max": float(np.nanmax(preds["error"][act])) if np.any(act) else None,
            "active_n": int(np.sum(act))}


def throw_balls(run, preds=None):
    """Per throw (as :func:`throws`): per ball seen in it, {"id", "min_distance", "t_min",
    "prediction"}: its closest approach to the UAV and :func:`prediction_stats` of its predictions
    for instants inside the throw (+0.5 s), with ``series`` (seconds since the throw's launch,
    error [m], active) for the figure."""
    run = _as_run(run)
    act = run.actual()
    preds = obstacle_predictions(run) if preds is None else preds
    out = []
    for th in throws(run):
        span = (th["launch"], th["end"])
        balls = []
        for i, (tb, pb, ab) in sorted(run.ball_tracks().items()):
            live = ab & T.in_window(tb, span)
            if not live.any() or act is None:
                continue
            d = T.distance_series(act[0], act[1], tb[live], pb[live])
            dmin, tmin = T.closest_approach(d[0], d[1], span)
            ball = {"id": i, "min_distance": dmin, "t_min": tmin, "prediction": None, "series": None}
            if preds is not None:
                sel = (preds["id"] == i) & T.in_window(preds["t_target"], (span[0], span[1] + 0.5))
                ball["prediction"] = prediction_stats(preds, sel)
                ball["series"] = (preds["t_target"][sel] - span[0], preds["error"][sel], preds["active"][sel])
            balls.append(ball)
        out.append(balls)
    return out


def obstacle_min_distance(run):
    """Smallest UAV-ball distance [m] over all throws (None if no throw), and the per-throw list."""
    per = throws(run)
    ds = [x["min_distance"] for x in per if x["min_distance"] is not None]
    return (min(ds) if ds else None), per


def recovery_time(run, tol=RECOVERY_TOL, since="closest", horizon=5.0):
    """Per throw, seconds until the UAV is back within ``tol`` [m] of the reference for good,
    counted from the ball's closest approach (``since="closest"``) or its launch
    (``since="launch"``); None where it did not recover within ``horizon`` or before the next throw.
    """
    run = _as_run(run)
    per = throws(run)
    ts = tracking_series(run, window=False)
    if ts is None or not per:
        return []
    norm = np.linalg.norm(ts[1], axis=1)
    out = []
    for i, th in enumerate(per):
        t_from = th["t_min"] if since == "closest" and th["t_min"] is not None else th["launch"]
        t_stop = per[i + 1]["launch"] if i + 1 < len(per) else None
        out.append(T.recovery_after(ts[0], norm, t_from, tol, horizon, t_stop))
    return out


def delay_summary(run, window=None):
    """Measured closed-loop delay (/delay) against the link emulator's true mean."""
    run = _as_run(run)
    d = run.get("delay")
    link = link_delays(run.link)
    out = {"link": link}
    if d is None or not len(d["t"]):
        return out
    w = _window(run, window)
    sel = T.in_window(d["t"], w)
    if not sel.any():
        sel = np.ones(len(d["t"]), dtype=bool)
    out["tau_new"] = T.percentiles(d["tau_new"][sel])
    out["tau_hat_final"] = float(d["tau_hat"][-1])
    out["tau_hat_mean"] = float(np.mean(d["tau_hat"][sel]))
    out["samples"], out["rejected"] = int(d["samples"][-1]), int(d["rejected"][-1])
    out["method"] = most_common(d["method"])
    if "changes" in d:
        out["changes"] = int(d["changes"][-1])
    synced = np.asarray(d["clock_synced"], dtype=bool) if "clock_synced" in d else np.zeros(len(d["t"]), bool)
    if synced.any():
        off = np.asarray(d["clock_offset"], dtype=float)[synced]
        out["clock_offset"] = {"final": float(off[-1]), "min": float(np.min(off)), "max": float(np.max(off)),
                               "error": float(np.asarray(d["clock_offset_error"], dtype=float)[synced][-1]),
                               "synced_share": float(np.mean(synced))}
    if link["closed_loop"]:
        out["tau_hat_rel_error"] = (out["tau_hat_final"] - link["closed_loop"]) / link["closed_loop"]
        # The loop-back also carries the edge's own share (the paper's d3: the stamp is taken
        # before the solve), measured here without the estimator: the edge recorder's receipt
        # of each command minus its stamp.
        cmd = run.get("cmd_stamped", "edge")
        if cmd is not None and len(cmd["t"]) and "bag_t" in cmd:
            out["edge_share"] = float(np.median(cmd["bag_t"] - cmd["t"]))
            out["closed_loop_truth"] = link["closed_loop"] + out["edge_share"]
            out["tau_hat_rel_error_closed_loop"] = (out["tau_hat_final"] - out["closed_loop_truth"]) / \
                out["closed_loop_truth"]
    return out


def command_rate(run, window=None):
    """Rate of /cmd_stamped on the edge (header stamps) and arrivals onboard (record times),
    and the share of commands that never arrived onboard or never came back as cmd_old.
    """
    run = _as_run(run)
    w = _window(run, window)
    out = {}
    edge = run.get("cmd_stamped", "edge")
    onboard = run.get("cmd_stamped", "onboard")
    if edge is not None:
        out["edge"] = T.rate(edge["t"], w)
    if onboard is not None:
        out["onboard"] = T.rate(onboard["bag_t"], w)
    old = run.get("cmd_old")
    if edge is not None:
        sent = set(edge["seq"][T.in_window(edge["t"], w)].astype(np.int64).tolist())
        if sent:
            for key, s in (("lost_down", onboard), ("lost_loopback", old)):
                if s is not None:
                    got = set(s["seq"].astype(np.int64).tolist())
                    out[key] = 1.0 - len(sent & got) / len(sent)
    return out


def _diagnostics_steps(run, window):
    """(/mpc/diagnostics series, mask of its steps inside ``window``; every step when none is), or
    (None, None) without it."""
    d = run.get("mpc/diagnostics")
    if d is None or not len(d["t"]):
        return None, None
    sel = T.in_window(d["t"], _window(run, window))
    if not sel.any():
        sel = np.ones(len(d["t"]), dtype=bool)
    return d, sel


def solver_summary(run, window=None):
    """Solve time [s] percentiles, deadline misses, success share and modes from /mpc/diagnostics."""
    run = _as_run(run)
    d, sel = _diagnostics_steps(run, window)
    if d is None:
        return None
    modes = collections.Counter(MODE_NAMES.get(int(m), str(int(m))) for m in d["mode"][sel])
    return {"solve_time": T.percentiles(d["solve_time"][sel], (50, 95, 99)), "steps": int(sel.sum()),
            "deadline_missed": int(np.sum(d["deadline_missed"][sel] > 0.5)),
            "deadline_miss_share": float(np.mean(d["deadline_missed"][sel] > 0.5)),
            "success_share": float(np.mean(d["success"][sel] > 0.5)), "modes": dict(modes),
            "solver": run.solver}


def fallback_summary(run, window=None):
    """Fallback steps (report.loop: mode not solved or health not OPTIMAL) of /mpc/diagnostics inside
    ``window``: {"steps", "fallback", "share", "causes": {"timeout": n, "busy": n, ...}}, or None."""
    run = _as_run(run)
    d, sel = _diagnostics_steps(run, window)
    if d is None:
        return None
    keep = np.nonzero(sel)[0]
    health = d["health"][sel] if "health" in d else None
    return L.fallback_summary(d["mode"][sel], health, [d["status"][i] for i in keep],
                              [d["solver"][i] for i in keep])


def edge_cpu(run):
    """The edge stack's CPU over the flight [% of one core] (report.loop.edge_cpu on run.yaml's
    ``resources``), or None where the run has no such measurement."""
    return L.edge_cpu(_as_run(run).meta.get("resources"))


def machine_load(run):
    """The machine's CPU over the flight besides the run's own processes (report.loop.machine_load on
    run.yaml's ``machine`` and ``resources``), or None."""
    run = _as_run(run)
    return L.machine_load(run.meta.get("machine"), run.meta.get("resources"))


def node_counters(run, nodes=("mpc", "optimizer")):
    """The last values the ``nodes`` published on the 1 Hz ``/diagnostics`` (cumulative since each
    node's start: timeouts, late answers, gc pauses, real-time threads, ...), the zero ones left
    out: {node: {key: value string}}; nodes without a status are absent."""
    d = _as_run(run).get("diagnostics")
    last = {}
    for status in (d["status"] if d is not None else []):
        for node, values in status.items():
            if node in nodes:
                last[node] = values
    return {node: {k: v for k, v in values.items() if v not in ("0", "0.0", "", "False")}
            for node, values in last.items()}


def edge_latency(run, window=None):
    """Odometry arriving at the edge to the command leaving it [s], approximated from the edge
    bag: the recorder's receipt of each /cmd_stamped minus measurement_received of the newest
    uav/predicted_state made before that command's stamp. Includes the recorder's own latency.
    """
    run = _as_run(run)
    cmd, ps = run.get("cmd_stamped", "edge"), run.get("uav/predicted_state")
    if cmd is None or ps is None or not len(ps["t"]):
        return None
    order = np.argsort(ps["t"])
    t_ps, recv = ps["t"][order], ps["t_recv"][order]
    sel = T.in_window(cmd["t"], _window(run, window))
    idx = np.searchsorted(t_ps, cmd["t"][sel], side="right") - 1
    ok = idx >= 0
    lat = cmd["bag_t"][sel][ok] - recv[idx[ok]]
    return T.percentiles(lat, (50, 99))


def trace_latency(run, window=None):
    """Exact latencies from the edge nodes' timing marks (``<run dir>/trace``, joined per command by
    paced5g_control.latency), for the commands stamped inside ``window``: {"steps", "end_to_end":
    percentiles of the edge tunnel's odometry receipt (odom_rx) to its send of the command (cmd_out)
    [s] (None when those marks are missing), "hops": {hop: {"count", "p50", "p99", "mean"}}}; None
    without marks (or without paced5g_control, on a machine that has only the bags)."""
    run = _as_run(run)
    directory = run.trace_dir()
    if directory is None:
        return None
    try:
        from paced5g_control import latency
    except ImportError:
        return None
    lo, hi = _window(run, window)
    rows = [r for r in latency.commands(latency.load(directory))
            if (lo is None or r["cmd"] * 1e-9 >= lo) and (hi is None or r["cmd"] * 1e-9 <= hi)]
    if not rows:
        return None
    return {"steps": len(rows), "end_to_end": T.percentiles([r[latency.END_TO_END] for r in rows
                                                            if r[latency.END_TO_END] is not None], (50, 99)),
            "hops": {name: dict(h._asdict()) for name, h in latency.summarize(rows).items()}}


TRACE_SOURCE = "trace marks, edge tunnel odom_rx -> cmd_out"
BAG_SOURCE = "bag times, approximate"   # the recorder's receipt of a command minus its state's arrival


_UNSET = object()


def odom_to_command(run, window=None, trace=_UNSET):
    """The edge's odometry-to-command latency the targets check: the trace marks' end-to-end when
    the run has them (``trace``: its :func:`trace_latency`, if already computed), else the bag
    approximation of :func:`edge_latency`. Percentiles [s] plus "source" (which one), or None."""
    run = _as_run(run)
    tr = trace_latency(run, window) if trace is _UNSET else trace
    if tr is not None and tr["end_to_end"] is not None:
        return dict(tr["end_to_end"], source=TRACE_SOURCE, kind="trace")
    lat = edge_latency(run, window)
    return None if lat is None else dict(lat, source=BAG_SOURCE, kind="bag")
