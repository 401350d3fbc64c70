"""The report's figures (paper Figs. 3-7, solver time, obstacle distance) as PNG files.

Headless: matplotlib's Agg backend, no display. Imported only when figures are drawn, so the
metrics and the Markdown need no matplotlib. Each function takes loaded runs
(:class:`paced5g_sim.report.run.Run`) and an output path, and returns the path written, or
None when the runs hold no data for that figure (the caller notes what was skipped).
Times on the x axes are seconds since each run's origin (the end of the take-off hold).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from paced5g_sim.report import metrics as R  # noqa: E402
from paced5g_sim.report import timeseries as T  # noqa: E402
from paced5g_sim.report.link import link_delays  # noqa: E402
from paced5g_sim.report.run import most_common  # noqa: E402

AXES = ("x", "y", "z")


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _finish_time_plot(fig, ax, path, ylabel, title, xnote=""):
    """Labels, grid and legend of a one-axis plot over time, then save."""
    ax.set_xlabel("time since end of take-off hold [s]%s" % xnote)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def _label(run):
    return "%s (%s)" % (run.name, {"with": "with estimator", "without": "without estimator",
                                   "obstacle": "obstacle thrown"}.get(run.kind, run.kind))


def _error_panels(runs, series_of, path, unit, scale, title):
    """Per-axis and Euclidean error over time of each run; ``series_of(run)`` gives (t, e) or None."""
    series = []
    for run in runs:
        ts = series_of(run, window=False)
        if ts is not None and ts[0].size:
            t0, w = run.t0(), run.window()
            series.append((_label(run), ts[0] - t0, ts[1], None if w[0] is None else w[0] - t0))
    if not series:
        return None
    fig, axs = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for label, t, e, t_eval in series:
        lines = [axs[k].plot(t, scale * e[:, k], lw=0.8, label=label)[0] for k in range(3)]
        axs[3].plot(t, scale * np.linalg.norm(e, axis=1), lw=0.8, color=lines[0].get_color(), label=label)
        if t_eval is not None:
            for ax in axs:
                ax.axvline(t_eval, color=lines[0].get_color(), ls=":", lw=0.8)
    for k, ax in enumerate(axs):
        ax.set_ylabel("%s [%s]" % ((AXES + ("Euclidean",))[k], unit))
        ax.grid(alpha=0.3)
    axs[0].set_title(title)
    axs[3].set_xlabel("time since end of take-off hold [s] (dotted: evaluation starts)")
    axs[3].legend(fontsize=8)
    return _save(fig, path)


def delay(run, path):
    """Fig. 3: instantaneous (tau_new) and estimated (tau_hat) closed-loop delay, link's true mean."""
    d = run.get("delay")
    if d is None or not len(d["t"]):
        return None
    t = d["t"] - run.t0()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, 1e3 * d["tau_new"], ".", ms=2, alpha=0.5, label="instantaneous tau_new")
    ax.plot(t, 1e3 * T.moving_average(d["tau_new"], 30), lw=1.0, label="moving average of tau_new (30 samples)")
    ax.plot(t, 1e3 * d["tau_hat"], lw=1.5, label="estimate tau_hat (%s)" % (most_common(d["method"]) or "?"))
    true = link_delays(run.link)["closed_loop"]
    if true:
        ax.axhline(1e3 * true, color="k", ls="--", lw=1, label="link emulator's true mean (down + up)")
    return _finish_time_plot(fig, ax, path, "closed-loop delay [ms]", "Closed-loop delay: %s" % run.name)


def tracking_error(runs, path):
    """Fig. 4: tracking error over time, with vs without the estimator."""
    return _error_panels(runs, R.tracking_series, path, "cm", 100.0, "Tracking error (actual - reference)")


def estimation_error(runs, path):
    """Fig. 6: estimation error per axis and Euclidean (prediction vs truth at its target time)."""
    return _error_panels(runs, R.estimation_series, path, "mm", 1000.0,
                         "Estimation error (predicted - true at measurement + tau)")


def _eval_slice(run, t, p):
    sel = T.in_window(t, run.window())
    return p[sel] if sel.any() else p


def _reference_xyz(runs):
    for run in runs:
        ref = run.get("reference")
        if ref is not None and len(ref["t"]):
            return _eval_slice(run, ref["t"], ref["p"])
    return None


def trajectories_3d(runs, path):
    """Fig. 5: 3D trajectories with and without compensation against the reference."""
    tracks = [(run, run.actual()) for run in runs]
    tracks = [(run, a) for run, a in tracks if a is not None]
    if not tracks:
        return None
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ref = _reference_xyz(runs)
    if ref is not None:
        ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1, label="reference")
    for run, (t, p, _) in tracks:
        q = _eval_slice(run, t, p)
        ax.plot(q[:, 0], q[:, 1], q[:, 2], lw=1, label=_label(run))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("Trajectories over the evaluation window")
    ax.legend(fontsize=8)
    return _save(fig, path)


def obstacle_avoidance(obstacle_runs, nominal_runs, path):
    """Fig. 7: UAV path with the obstacle thrown vs without, and the ball's path (3D and top view)."""
    with_ball = [(run, run.actual(), run.obstacle_track()) for run in obstacle_runs]
    with_ball = [x for x in with_ball if x[1] is not None and x[2] is not None]
    if not with_ball:
        return None
    fig = plt.figure(figsize=(12, 5.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    ref = _reference_xyz(obstacle_runs + nominal_runs)
    if ref is not None:
        ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1, label="reference")
        ax2.plot(ref[:, 0], ref[:, 1], "k--", lw=1, label="reference")
    for run in nominal_runs:
        act = run.actual()
        if act is not None:
            q = _eval_slice(run, act[0], act[1])
            ax3.plot(q[:, 0], q[:, 1], q[:, 2], lw=1, alpha=0.7, label="UAV without obstacle: %s" % run.name)
            ax2.plot(q[:, 0], q[:, 1], lw=1, alpha=0.7, label="UAV without obstacle: %s" % run.name)
    for run, act, (t, _, p_ball, active, _) in with_ball:
        q = _eval_slice(run, act[0], act[1])
        ax3.plot(q[:, 0], q[:, 1], q[:, 2], lw=1.2, label="UAV with obstacle: %s" % run.name)
        ax2.plot(q[:, 0], q[:, 1], lw=1.2, label="UAV with obstacle: %s" % run.name)
        for i, th in enumerate(R.throws(run)):
            seg = (t >= th["launch"]) & (t <= th["end"]) & active
            b = p_ball[seg]
            label = "ball" if i == 0 else None
            ax3.plot(b[:, 0], b[:, 1], b[:, 2], color="tab:red", lw=1.2, label=label)
            ax2.plot(b[:, 0], b[:, 1], color="tab:red", lw=1.2, label=label)
            if th["t_min"] is not None:
                pu = T.interp([th["t_min"]], act[0], act[1])[0]
                ax3.scatter([pu[0]], [pu[1]], [pu[2]], color="tab:red", marker="x")
                ax2.annotate("throw %d: %.0f cm" % (i + 1, 100 * th["min_distance"]), pu[:2], fontsize=8)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    ax3.set_title("Obstacle avoidance (x: UAV at closest approach)")
    ax2.set_title("Top view")
    return _save(fig, path)


def disturbance(run, path):
    """The observer's bias d per axis over time (uav/predicted_state), frozen samples marked."""
    ps = run.get("uav/predicted_state")
    if ps is None or "d" not in ps or not len(ps["t"]) or not np.any(np.isfinite(ps["d"])):
        return None
    t = ps["t"] - run.t0()
    d = np.asarray(ps["d"], dtype=float).reshape(-1, 3)
    fig, ax = plt.subplots(figsize=(8, 4))
    for k, name in enumerate(AXES):
        ax.plot(t, d[:, k], lw=1.0, label="d_%s" % name)
    frozen = np.array([s == "frozen" for s in ps.get("disturbance_state", [])], dtype=bool)
    if frozen.size == len(t) and frozen.any():
        ax.plot(t[frozen], d[frozen, 2], "k.", ms=2, label="frozen (input unknown or saturated)")
    return _finish_time_plot(fig, ax, path, "acceleration bias d [m/s^2]",
                             "Disturbance observer: %s (%s)" % (run.name, getattr(run, "mismatch", None) or "?"))


def solver_time(runs, path):
    """Solve time per MPC step over time, with the loop period."""
    have = [(run, run.get("mpc/diagnostics")) for run in runs]
    have = [(run, d) for run, d in have if d is not None and len(d["t"])]
    if not have:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    periods = []
    for run, d in have:
        ax.plot(d["t"] - run.t0(), 1e3 * d["solve_time"], lw=0.6, label=run.name)
        miss = d["deadline_missed"] > 0.5
        if miss.any():
            ax.plot(d["t"][miss] - run.t0(), 1e3 * d["solve_time"][miss], "rx", ms=4)
        if len(d["t"]) > 1:
            periods.append(float(np.median(np.diff(np.sort(d["t"])))))
    if periods:
        ax.axhline(1e3 * np.median(periods), color="k", ls="--", lw=1, label="loop period")
    return _finish_time_plot(fig, ax, path, "solve time [ms]", "Optimizer solve time", " (x: deadline missed)")


def obstacle_distance(run, path):
    """UAV-ball distance over time while the ball flies, with r_d and r_s + r_d."""
    dist = R.obstacle_distance_series(run)
    if dist is None or not dist[0].size:
        return None
    t0 = run.t0()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(dist[0] - t0, dist[1], ".", ms=1.5, label="actual distance (%s)" % run.obstacle_track()[4])
    diag = run.get("mpc/diagnostics")
    if diag is not None:
        ok = np.isfinite(diag["min_obstacle_distance"]) & (diag["min_obstacle_distance"] < 1e3)
        if ok.any():
            ax.plot(diag["t"][ok] - t0, diag["min_obstacle_distance"][ok], ".", ms=1.5, alpha=0.6,
                    label="MPC's predicted minimum over the horizon")
    r_s, r_d = run.radii
    if r_d is not None:
        ax.axhline(r_d, color="tab:red", ls="--", lw=1, label="r_d = %.2f m" % r_d)
        if r_s is not None:
            ax.axhline(r_s + r_d, color="tab:orange", ls="--", lw=1, label="r_s + r_d = %.2f m" % (r_s + r_d))
    ax.set_ylim(bottom=0)
    return _finish_time_plot(fig, ax, path, "UAV-ball distance [m]", "Distance to the thrown ball: %s" % run.name)


def obstacle_prediction(run, path):
    """Per throw and ball: the obstacle prediction's error against the truth over the seconds since
    launch (log scale; filled dots: predictions published active), with the 1 cm and 5 cm targets."""
    per = [(i, b) for i, balls in enumerate(R.throw_balls(run)) for b in balls if b["series"] is not None]
    if not per:
        return None
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, b in per:
        t, e, a = b["series"]
        ok = np.isfinite(e)
        line, = ax.plot(t[ok], np.maximum(e[ok], 1e-5), "-", lw=0.8, alpha=0.7,
                        label="throw %d ball %d" % (i + 1, b["id"]))
        on = ok & a
        ax.plot(t[on], np.maximum(e[on], 1e-5), ".", ms=3, color=line.get_color())
    ax.axhline(0.01, color="tab:orange", ls="--", lw=1, label="1 cm (p95 target)")
    ax.axhline(0.05, color="tab:red", ls="--", lw=1, label="5 cm (active max)")
    ax.set_yscale("log")
    ax.set_xlabel("time since launch of the instant predicted [s]")
    ax.set_ylabel("prediction error [m]")
    ax.set_title("Obstacle prediction error per throw: %s" % run.name)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)
