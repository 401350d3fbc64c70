"""One report from many runs: collect each run's metrics, draw the figures, write the files.

Runs are grouped by link profile; within a group the scenario 1 runs with and without the
estimator fill Table II and the scenario 2 runs the obstacle section. Anything that cannot be
computed is collected per run as "not computed" instead of failing, and a figure that fails
never costs the report (matplotlib is imported only when figures are drawn).
"""
from __future__ import annotations

import collections
import json
import math
import os

import numpy as np

from paced5g_sim.report import markdown
from paced5g_sim.report import metrics as R
from paced5g_sim.report.fmt import slug
from paced5g_sim.report.targets import PAPER_TABLE2


def run_metrics(run):
    """Every metric of one run as one dict (what metrics.json holds per run)."""
    m = {"name": run.name, "source": run.source, "kind": run.kind, "scenario": run.scenario,
         "compensation": run.compensation, "predictor": run.predictor, "solver": run.solver,
         "link_profile": run.link_profile, "mismatch": run.mismatch, "window": run.window(), "t0": run.t0(),
         "actual": run.actual()[2] if run.actual() else None}
    m["r_s"], m["r_d"] = run.radii
    m["tracking"] = R.tracking_rms(run)
    m["estimation"] = R.estimation_rms(run)
    m["obstacle_estimation"] = R.estimation_rms(run, which="obstacle") if run.obstacle_track() else None
    m["delay"] = R.delay_summary(run)
    m["disturbance"] = R.disturbance_summary(run)
    m["commands"] = R.command_rate(run)
    m["solver_stats"] = R.solver_summary(run)
    m["fallback"] = R.fallback_summary(run)
    m["edge_latency"] = R.edge_latency(run)
    m["trace_latency"] = R.trace_latency(run)
    m["odom_to_command"] = R.odom_to_command(run, trace=m["trace_latency"])
    m["edge_cpu"] = R.edge_cpu(run)
    m["machine_load"] = R.machine_load(run)
    m["counters"] = R.node_counters(run)
    m["throws"] = R.throws(run)
    for th, r in zip(m["throws"], R.recovery_time(run)):
        th["recovery"] = r
    preds = R.obstacle_predictions(run)
    for th, balls in zip(m["throws"], R.throw_balls(run, preds)):
        th["balls"] = [{k: v for k, v in b.items() if k != "series"} for b in balls]
    if m["obstacle_estimation"] is None and preds is not None:
        e = preds["error"][preds["active"] & preds["in_flight"] & np.isfinite(preds["error"])]
        m["obstacle_estimation"] = {"euc": float(np.sqrt(np.mean(e ** 2))), "n": int(e.size)} if e.size else None
    return m


def not_computed(run, m):
    """What the report could not compute for ``run`` (its metrics ``m``), and the run's warnings."""
    miss = []
    if m["actual"] is None:
        miss.append("actual position: no sim/ground_truth and no uav/odometry")
    elif "ground truth" in m["actual"]:
        miss.append("ground truth: not recorded, %s stands in for the actual position" % m["actual"])
    if run.get("reference") is None:
        miss.append("tracking error: no /reference")
    elif m["tracking"] is None:
        miss.append("tracking error: no samples inside the window %s" % (m["window"],))
    if run.get("uav/predicted_state") is None:
        miss.append("estimation error: no /uav/predicted_state")
    for key, topic in (("delay", "delay"), ("solver_stats", "mpc/diagnostics")):
        if run.get(topic) is None:
            miss.append("%s: no /%s" % (key, topic))
    if run.link is None:
        miss.append("link's true delay: no link.json")
    if run.scenario == 2 and not m["throws"]:
        miss.append("throws: the ball was never seen active")
    return miss + list(run.warnings)


def jsonable(o):
    """Plain JSON: numpy scalars and arrays to Python, tuples to lists, NaN and inf to null."""
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if hasattr(o, "tolist"):
        return jsonable(o.tolist())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _note(tag):
    return " (link profile %s)" % tag


class Report:
    """Collects the metrics of all runs, writes figures, report.md and metrics.json."""

    def __init__(self, runs, out_dir, figures=True, batch=None):
        """``batch``: bench_throws.py's --json output ({delay ms: {"stats", "rows"}}), or None."""
        self.runs = runs
        self.batch = batch
        self.out = out_dir
        self.figures = figures
        self.missing = collections.defaultdict(list)  # run name (or "figures") -> what could not be computed
        self.metrics = {}
        self.fig_paths = []  # (caption, file name)
        self.groups = collections.OrderedDict()  # link profile -> runs

    def _figure(self, func, caption, fname, *args):
        if not self.figures:
            return
        from paced5g_sim.report import figures as F

        try:
            done = getattr(F, func)(*args, os.path.join(self.out, fname))
        except Exception as exc:  # a figure must never cost the report
            self.missing["figures"].append("%s: %s: %s" % (fname, type(exc).__name__, exc))
            return
        if done:
            self.fig_paths.append((caption, fname))
        else:
            self.missing["figures"].append("%s: no data" % fname)

    def _group_figures(self, tag, runs):
        s1 = [r for r in runs if r.kind in ("with", "without", "unknown")]  # unknown: e.g. a user's own flight
        with_est = [r for r in runs if r.kind in ("with", "unknown")]
        obst = [r for r in runs if r.kind == "obstacle"]
        sfx = "" if len(self.groups) == 1 else "_" + slug(tag)
        if s1:
            self._figure("tracking_error", "Fig. 4: tracking error over time%s" % _note(tag), "fig4_tracking_error%s.png" % sfx, s1)
            self._figure("trajectories_3d", "Fig. 5: 3D trajectories%s" % _note(tag), "fig5_trajectories%s.png" % sfx, s1)
        if with_est or obst:
            self._figure("estimation_error", "Fig. 6: estimation error%s" % _note(tag), "fig6_estimation_error%s.png" % sfx,
                         with_est or obst)
        if obst:
            self._figure("obstacle_avoidance", "Fig. 7: obstacle avoidance%s" % _note(tag), "fig7_obstacle%s.png" % sfx,
                         obst, [r for r in runs if r.kind == "with"])
        self._figure("solver_time", "Solver time%s" % _note(tag), "solver_time%s.png" % sfx, runs)

    def _run_figures(self, run):
        self._figure("delay", "Fig. 3: closed-loop delay, %s" % run.name, "fig3_delay_%s.png" % slug(run.name), run)
        self._figure("disturbance", "Disturbance estimate, %s" % run.name, "disturbance_%s.png" % slug(run.name), run)
        if run.obstacle_track() is not None:
            self._figure("obstacle_distance", "UAV-ball distance, %s" % run.name,
                         "obstacle_distance_%s.png" % slug(run.name), run)
        if run.get("obstacles/predicted_state") is not None:
            self._figure("obstacle_prediction", "Obstacle prediction error per throw, %s" % run.name,
                         "obstacle_prediction_%s.png" % slug(run.name), run)

    def build(self):
        """Write everything into the output directory; returns the path of report.md."""
        os.makedirs(self.out, exist_ok=True)
        for run in self.runs:
            m = self.metrics[run.name] = run_metrics(run)
            self.missing[run.name].extend(not_computed(run, m))
        for run in self.runs:
            self.groups.setdefault(run.link_profile or "unknown", []).append(run)
        for tag, runs in self.groups.items():
            self._group_figures(tag, runs)
        for run in self.runs:
            self._run_figures(run)
        md = markdown.document(self.runs, self.groups, self.metrics, self.fig_paths, self.missing, self.batch)
        path = os.path.join(self.out, "report.md")
        with open(path, "w") as f:
            f.write("\n".join(md) + "\n")
        with open(os.path.join(self.out, "metrics.json"), "w") as f:
            json.dump(jsonable({"runs": self.metrics, "not_computed": self.missing, "paper_table2_cm": PAPER_TABLE2,
                                "throw_batch": {d: b["stats"] for d, b in (self.batch or {}).items()}}),
                      f, indent=1, allow_nan=False)
        return path
