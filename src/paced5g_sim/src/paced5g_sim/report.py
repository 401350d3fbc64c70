"""The mission report: paper Table II for our runs, summary numbers against the targets, figures.

    scripts/report.py RUN_DIR [RUN_DIR | BAG ...] --out DIR
    scripts/report.py --edge-bag edge.bag --onboard-bag onboard.bag [--link-json J] [--run-yaml Y] --out DIR

From bags alone (no master). Runs are grouped by link profile; within a group the scenario 1
runs with and without the estimator fill Table II and the scenario 2 runs the obstacle
section. Writes DIR/report.md, DIR/metrics.json and the PNG figures, and prints the path of
report.md. Anything that cannot be computed (a missing topic, no ground truth) is listed
under "Not computed" instead of failing. Run directory layout and run.yaml schema: see
:mod:`paced5g_sim.report_run`.
"""
from __future__ import annotations

import argparse
import collections
import json
import math
import os
import re
import sys

from paced5g_sim import report_run as R

# Paper Table II (hardware flight, ~67 ms closed-loop delay), centimetres.
PAPER_TABLE2 = {
    "with": {"x": 4.46, "y": 3.75, "z": 0.90, "euc": 5.70},
    "without": {"x": 6.45, "y": 32.99, "z": 2.28, "euc": 33.55},
    "estimation": {"x": 0.49, "y": 0.50, "z": 0.11, "euc": 0.69},
}
ROW_TITLES = {"with": "with estimator", "without": "without estimator", "estimation": "estimation error"}
# The targets for the report (benchmark, not CI gates).
TARGET_EUC_WITH = 0.030  # [m]
TARGET_ESTIMATION = 0.005  # [m]
TARGET_RATIO = 5.0
TARGET_TAU_REL = 0.10
TARGET_RATE, TARGET_RATE_TOL = 30.0, 2.0
TARGET_MISS_SHARE = 0.005
TARGET_LAT_P50, TARGET_LAT_P99 = 0.010, 0.020
TARGET_RECOVERY = 2.0  # [s]


def _f(x, scale=1.0, digits=2, unit=""):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return "%.*f%s" % (digits, scale * x, unit)


def _ok(cond):
    return "n/a" if cond is None else ("yes" if cond else "**no**")


def _slug(text):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("_") or "run"


class Report:
    """Collects the metrics of all runs, writes figures, markdown and JSON."""

    def __init__(self, runs, out_dir, figures=True):
        self.runs = runs
        self.out = out_dir
        self.figures = figures
        self.missing = collections.defaultdict(list)  # run name -> what could not be computed
        self.metrics = {}
        self.fig_paths = []  # (caption, file name)

    # ---- metrics ---------------------------------------------------------------------------
    def _compute(self, run):
        m = {"name": run.name, "source": run.source, "kind": run.kind, "scenario": run.scenario,
             "compensation": run.compensation, "predictor": run.predictor, "solver": run.solver,
             "link_profile": run.link_profile, "window": run.window(), "t0": run.t0(),
             "actual": run.actual()[2] if run.actual() else None}
        m["r_s"], m["r_d"] = run.radii
        m["tracking"] = R.tracking_rms(run)
        m["estimation"] = R.estimation_rms(run)
        m["obstacle_estimation"] = R.estimation_rms(run, which="obstacle") if run.obstacle_track() else None
        m["delay"] = R.delay_summary(run)
        m["commands"] = R.command_rate(run)
        m["solver_stats"] = R.solver_summary(run)
        m["edge_latency"] = R.edge_latency(run)
        m["throws"] = R.throws(run)
        rec = R.recovery_time(run)
        for th, r in zip(m["throws"], rec):
            th["recovery"] = r
        miss = self.missing[run.name]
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
        miss.extend(run.warnings)
        return m

    # ---- figures ---------------------------------------------------------------------------
    def _figure(self, func, caption, fname, *args):
        if not self.figures:
            return
        from paced5g_sim import report_figures as F

        path = os.path.join(self.out, fname)
        try:
            done = getattr(F, func)(*args, path)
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
        sfx = "" if len(self.groups) == 1 else "_" + _slug(tag)
        if s1:
            self._figure("tracking_error", "Fig. 4: tracking error over time%s" % tag_note(tag), "fig4_tracking_error%s.png" % sfx, s1)
            self._figure("trajectories_3d", "Fig. 5: 3D trajectories%s" % tag_note(tag), "fig5_trajectories%s.png" % sfx, s1)
        if with_est or obst:
            self._figure("estimation_error", "Fig. 6: estimation error%s" % tag_note(tag), "fig6_estimation_error%s.png" % sfx,
                         with_est or obst)
        if obst:
            self._figure("obstacle_avoidance", "Fig. 7: obstacle avoidance%s" % tag_note(tag), "fig7_obstacle%s.png" % sfx,
                         obst, [r for r in runs if r.kind == "with"])
        self._figure("solver_time", "Solver time%s" % tag_note(tag), "solver_time%s.png" % sfx, runs)

    # ---- markdown --------------------------------------------------------------------------
    def _table2(self, runs):
        lines = ["| controller | source | x (cm) | y (cm) | z (cm) | Euc RMS (cm) | mean distance (cm) | samples |",
                 "|---|---|---|---|---|---|---|---|"]
        best = {}
        for kind in ("with", "without", "estimation"):
            p = PAPER_TABLE2[kind]
            lines.append("| %s | paper (hardware) | %.2f | %.2f | %.2f | %.2f | | |" % (ROW_TITLES[kind], p["x"], p["y"], p["z"], p["euc"]))
            key = "estimation" if kind == "estimation" else "tracking"
            for run in [r for r in runs if r.kind == ("with" if kind == "estimation" else kind)]:
                v = self.metrics[run.name][key]
                if v is None:
                    lines.append("| %s | ours: %s | n/a | n/a | n/a | n/a | n/a | 0 |" % (ROW_TITLES[kind], run.name))
                    continue
                best.setdefault(kind, v["euc"])
                lines.append("| %s | ours: %s | %s | %s | %s | %s | %s | %d |" % (
                    ROW_TITLES[kind], run.name, _f(v["x"], 100), _f(v["y"], 100), _f(v["z"], 100),
                    _f(v["euc"], 100), _f(v["mean_euc"], 100), v["n"]))
        return lines, best

    def _targets(self, runs, best):
        rows = []
        w, wo, est = best.get("with"), best.get("without"), best.get("estimation")
        if w is not None:
            rows.append(("Euclidean RMS with estimator <= 3.0 cm (paper 5.70)", _f(w, 100, unit=" cm"), _ok(w <= TARGET_EUC_WITH)))
        if est is not None:
            rows.append(("estimation error RMS <= 0.5 cm (paper 0.69)", _f(est, 100, unit=" cm"), _ok(est <= TARGET_ESTIMATION)))
        if w and wo is not None:
            rows.append(("without estimator >= 5x worse (paper 5.9x)", "%.1fx" % (wo / w), _ok(wo / w >= TARGET_RATIO)))
        for run in runs:
            m = self.metrics[run.name]
            rel = m["delay"].get("tau_hat_rel_error")
            if rel is not None:
                rows.append(("%s: tau_hat within 10%% of the link's true mean" % run.name,
                             "%s vs %s (%+.1f%%)" % (_f(m["delay"]["tau_hat_final"], 1e3, 1, " ms"),
                                                     _f(m["delay"]["link"]["closed_loop"], 1e3, 1, " ms"), 100 * rel),
                             _ok(abs(rel) <= TARGET_TAU_REL)))
            rel_cl = m["delay"].get("tau_hat_rel_error_closed_loop")
            if rel_cl is not None:
                rows.append(("%s: tau_hat within 10%% of link + the edge's own share (d3)" % run.name,
                             "%s vs %s + %s (%+.1f%%)" % (_f(m["delay"]["tau_hat_final"], 1e3, 1, " ms"),
                                                          _f(m["delay"]["link"]["closed_loop"], 1e3, 1, " ms"),
                                                          _f(m["delay"]["edge_share"], 1e3, 1, " ms"), 100 * rel_cl),
                             _ok(abs(rel_cl) <= TARGET_TAU_REL)))
            rate = (m["commands"].get("edge") or {}).get("mean")
            if rate is not None:
                rows.append(("%s: cmd_stamped at 30 +- 2 Hz" % run.name, _f(rate, 1, 2, " Hz"),
                             _ok(abs(rate - TARGET_RATE) <= TARGET_RATE_TOL)))
            ss = m["solver_stats"]
            if ss is not None:
                rows.append(("%s: deadline misses < 0.5%%" % run.name, "%d of %d (%.2f%%)" % (
                    ss["deadline_missed"], ss["steps"], 100 * ss["deadline_miss_share"]),
                    _ok(ss["deadline_miss_share"] < TARGET_MISS_SHARE)))
            lat = m["edge_latency"]
            if lat is not None:
                rows.append(("%s: odometry-to-command at the edge p50 <= 10 ms, p99 <= 20 ms (from bag times)" % run.name,
                             "%s / %s" % (_f(lat["p50"], 1e3, 1, " ms"), _f(lat["p99"], 1e3, 1, " ms")),
                             _ok(lat["p50"] <= TARGET_LAT_P50 and lat["p99"] <= TARGET_LAT_P99)))
            r_d = m["r_d"]
            for i, th in enumerate(m["throws"]):
                d = th["min_distance"]
                rows.append(("%s throw %d: min UAV-ball distance >= r_d%s" % (run.name, i + 1, "" if r_d is None else " = %.2f m" % r_d),
                             _f(d, 100, 1, " cm"), _ok(None if (d is None or r_d is None) else d >= r_d)))
                rec = th.get("recovery")
                rows.append(("%s throw %d: back within 10 cm within 2 s" % (run.name, i + 1),
                             "not recovered" if rec is None else _f(rec, 1, 2, " s"),
                             _ok(rec is not None and rec <= TARGET_RECOVERY)))
        if not rows:
            return []
        return ["| target | measured | met |", "|---|---|---|"] + ["| %s | %s | %s |" % r for r in rows]

    def _profiles(self):
        """One row per link profile: delay, Euclidean RMS with / without, their ratio, estimation."""
        lines = ["| link profile | tau_hat (ms) | link mean (ms) | with estimator Euc (cm) | without Euc (cm) | "
                 "without / with | estimation Euc (cm) |", "|---|---|---|---|---|---|---|"]
        for tag, runs in self.groups.items():
            def first(kind, key, runs=runs):
                vals = [self.metrics[r.name][key] for r in runs if r.kind == kind and self.metrics[r.name][key]]
                return vals[0]["euc"] if vals else None
            w, wo, est = first("with", "tracking"), first("without", "tracking"), first("with", "estimation")
            delays = [self.metrics[r.name]["delay"] for r in runs]
            tau = next((d["tau_hat_final"] for d in delays if "tau_hat_final" in d), None)
            link = next((d["link"]["closed_loop"] for d in delays if d["link"]["closed_loop"]), None)
            lines.append("| %s | %s | %s | %s | %s | %s | %s |" % (
                tag, _f(tau, 1e3, 1), _f(link, 1e3, 1), _f(w, 100), _f(wo, 100),
                "%.1fx" % (wo / w) if (w and wo is not None) else "n/a", _f(est, 100)))
        return lines

    def _run_details(self, run):
        m = self.metrics[run.name]
        out = ["### %s" % run.name, ""]
        w = m["window"]
        out.append("- scenario %d, %s; predictor %s; solver %s; link profile %s" % (
            m["scenario"], {"with": "estimator on", "without": "estimator off", "obstacle": "obstacle thrown",
                            "unknown": "estimator on/off unknown"}[m["kind"]],
            m["predictor"] or "n/a", m["solver"] or "n/a", m["link_profile"] or "n/a"))
        out.append("- evaluation window: %s s to %s s after the take-off hold (absolute %s to %s); actual position from %s" % (
            _f(None if w[0] is None else w[0] - m["t0"]), _f(None if w[1] is None else w[1] - m["t0"]),
            _f(w[0], digits=3), _f(w[1], digits=3), m["actual"] or "n/a"))
        tr = m["tracking"]
        if tr:
            out.append("- tracking RMS x/y/z/Euc: %s / %s / %s / %s cm, max %s cm" % (
                _f(tr["x"], 100), _f(tr["y"], 100), _f(tr["z"], 100), _f(tr["euc"], 100), _f(tr["max_euc"], 100)))
        es = m["estimation"]
        if es:
            out.append("- UAV estimation RMS x/y/z/Euc: %s / %s / %s / %s cm (%d predictions)" % (
                _f(es["x"], 100, 3), _f(es["y"], 100, 3), _f(es["z"], 100, 3), _f(es["euc"], 100, 3), es["n"]))
        oe = m["obstacle_estimation"]
        if oe:
            out.append("- obstacle estimation RMS Euc: %s cm (%d predictions)" % (_f(oe["euc"], 100, 2), oe["n"]))
        d = m["delay"]
        link = d["link"]
        if "tau_new" in d and d["tau_new"]:
            tn = d["tau_new"]
            out.append("- delay (%s, %d samples, %d rejected): tau_hat %s at the end; tau_new mean %s, p50 %s, p99 %s, max %s" % (
                d["method"] or "?", d["samples"], d["rejected"], _f(d["tau_hat_final"], 1e3, 1, " ms"),
                _f(tn["mean"], 1e3, 1, " ms"), _f(tn["p50"], 1e3, 1, " ms"), _f(tn["p99"], 1e3, 1, " ms"), _f(tn["max"], 1e3, 1, " ms")))
        if link["closed_loop"] is not None:
            out.append("- link emulator (%s): true mean delay down %s + up %s = %s" % (
                link["profile"] or "?", _f(link["down"], 1e3, 1, " ms"), _f(link["up"], 1e3, 1, " ms"),
                _f(link["closed_loop"], 1e3, 1, " ms")))
        c = m["commands"]
        for key, what in (("edge", "cmd_stamped sent (edge stamps)"), ("onboard", "cmd_stamped received onboard")):
            r = c.get(key)
            if r:
                out.append("- %s: %s mean, 1 s bins %s to %s, largest gap %s" % (
                    what, _f(r["mean"], 1, 2, " Hz"), _f(r["bin_min"], 1, 0), _f(r["bin_max"], 1, 0, " Hz"), _f(r["max_gap"], 1e3, 0, " ms")))
        for key, what in (("lost_down", "commands that never arrived onboard"), ("lost_loopback", "commands that never came back as cmd_old")):
            if key in c:
                out.append("- %s: %.2f%%" % (what, 100 * c[key]))
        ss = m["solver_stats"]
        if ss:
            st = ss["solve_time"]
            out.append("- solver %s: solve time p50 %s, p95 %s, p99 %s, max %s; deadline misses %d of %d; success %.1f%%; modes %s" % (
                ss["solver"] or "?", _f(st["p50"], 1e3, 2, " ms"), _f(st["p95"], 1e3, 2, " ms"), _f(st["p99"], 1e3, 2, " ms"),
                _f(st["max"], 1e3, 2, " ms"), ss["deadline_missed"], ss["steps"], 100 * ss["success_share"],
                ", ".join("%s %d" % kv for kv in sorted(ss["modes"].items()))))
        lat = m["edge_latency"]
        if lat:
            out.append("- odometry arrival to command recorded, at the edge: p50 %s, p99 %s, max %s" % (
                _f(lat["p50"], 1e3, 1, " ms"), _f(lat["p99"], 1e3, 1, " ms"), _f(lat["max"], 1e3, 1, " ms")))
        if m["throws"]:
            r_s, r_d = m["r_s"], m["r_d"]
            out += ["", "| throw | launch (s) | ball gone (s) | closest (s) | min distance (cm) | >= r_d | >= r_s + r_d | recovery (s) |",
                    "|---|---|---|---|---|---|---|---|"]
            for i, th in enumerate(m["throws"]):
                dmin = th["min_distance"]
                out.append("| %d | %s | %s | %s | %s | %s | %s | %s |" % (
                    i + 1, _f(th["launch"] - m["t0"]), _f(th["end"] - m["t0"]),
                    _f(None if th["t_min"] is None else th["t_min"] - m["t0"]), _f(dmin, 100, 1),
                    _ok(None if dmin is None or r_d is None else dmin >= r_d),
                    _ok(None if dmin is None or r_d is None or r_s is None else dmin >= r_s + r_d),
                    "not recovered" if th.get("recovery") is None else _f(th["recovery"])))
            out.append("")
            out.append("Recovery: from the closest approach until the error stays below 10 cm (until the next throw, at most 5 s). "
                       "r_s = %s m, r_d = %s m." % (_f(r_s), _f(r_d)))
        return out

    def build(self):
        os.makedirs(self.out, exist_ok=True)
        for run in self.runs:
            self.metrics[run.name] = self._compute(run)
        self.groups = collections.OrderedDict()
        for run in self.runs:
            self.groups.setdefault(run.link_profile or "unknown", []).append(run)
        for tag, runs in self.groups.items():
            self._group_figures(tag, runs)
        for run in self.runs:
            self._figure("delay", "Fig. 3: closed-loop delay, %s" % run.name, "fig3_delay_%s.png" % _slug(run.name), run)
            if run.obstacle_track() is not None:
                self._figure("obstacle_distance", "UAV-ball distance, %s" % run.name,
                             "obstacle_distance_%s.png" % _slug(run.name), run)
        md = self._markdown()
        path = os.path.join(self.out, "report.md")
        with open(path, "w") as f:
            f.write("\n".join(md) + "\n")
        with open(os.path.join(self.out, "metrics.json"), "w") as f:
            json.dump(_jsonable({"runs": self.metrics, "not_computed": self.missing, "paper_table2_cm": PAPER_TABLE2}),
                      f, indent=1, allow_nan=False)
        return path

    def _markdown(self):
        md = ["# PACED-5G mission report", "",
              "Computed from the recorded bags alone (no ROS master). Errors are actual minus reference at the same "
              "time; the estimation error compares each PredictedState with the truth at measurement_stamp + tau "
              "(docs/interfaces.md). Euc RMS is sqrt(mean |e|^2); the paper's \"Euc\" column is below the RMS "
              "combination of its own per-axis values (sqrt(4.46^2+3.75^2+0.90^2) = 5.90, not 5.70), so it is "
              "probably the mean distance, shown here as \"mean distance\".", "",
              "## Runs", "", "| run | scenario | estimator | predictor | link profile | solver | actual position | source |",
              "|---|---|---|---|---|---|---|---|"]
        for run in self.runs:
            m = self.metrics[run.name]
            md.append("| %s | %d | %s | %s | %s | %s | %s | `%s` |" % (
                run.name, m["scenario"], {True: "on", False: "off"}.get(m["compensation"], "n/a"), m["predictor"] or "n/a",
                m["link_profile"] or "n/a", m["solver"] or "n/a", m["actual"] or "n/a", run.source))
        for tag, runs in self.groups.items():
            md += ["", "## Table II: position tracking, link profile %s" % tag, ""]
            table, best = self._table2(runs)
            md += table
            targets = self._targets(runs, best)
            if targets:
                md += ["", "### Targets, link profile %s" % tag, ""] + targets
        if len(self.groups) > 1:
            md += ["", "## Across link profiles (where compensation stops being enough)", ""] + self._profiles()
        md += ["", "## Per run"]
        for run in self.runs:
            md += [""] + self._run_details(run)
        md += self._resources()
        if self.fig_paths:
            md += ["", "## Figures"]
            for caption, fname in self.fig_paths:
                md += ["", "### %s" % caption, "", "![%s](%s)" % (caption, fname)]
        missing = [(k, v) for k, v in self.missing.items() if v]
        if missing:
            md += ["", "## Not computed", ""]
            for name, items in missing:
                md += ["- %s: %s" % (name, item) for item in items]
        return md


    def _resources(self):
        """CPU and peak memory per process, as the mission runner measured them (run.yaml)."""
        runs = [r for r in self.runs if isinstance(r.meta.get("resources"), list) and r.meta["resources"]]
        if not runs:
            return []
        md = ["", "## CPU and memory per process", "",
              "CPU over the flight in %% of one core (the machine has %d); peak RSS since the process "
              "started. `edge/*` is the edge graph (its master included when the runner started it)." % os.cpu_count(),
              "", "| run | edge CPU % | edge peak RSS sum (MiB) | all CPU % | busiest processes |", "|---|---|---|---|---|"]
        for run in runs:
            rows = [r for r in run.meta["resources"] if isinstance(r, dict)]
            edge = [r for r in rows if str(r.get("process", "")).startswith(("edge/", "roscore_edge/"))]
            top = sorted(rows, key=lambda r: -float(r.get("cpu_percent", 0)))[:4]
            md.append("| %s | %.1f | %.0f | %.1f | %s |" % (
                run.name, sum(float(r.get("cpu_percent", 0)) for r in edge),
                sum(float(r.get("rss_peak_mib", 0)) for r in edge),
                sum(float(r.get("cpu_percent", 0)) for r in rows),
                ", ".join("%s %.0f%%" % (r.get("process"), float(r.get("cpu_percent", 0))) for r in top)))
        run = runs[0]
        md += ["", "Per process, %s:" % run.name, "", "| process | CPU % | peak RSS (MiB) |", "|---|---|---|"]
        for r in run.meta["resources"]:
            if isinstance(r, dict):
                md.append("| %s | %s | %s |" % (r.get("process"), r.get("cpu_percent"), r.get("rss_peak_mib")))
        return md


def tag_note(tag):
    return " (link profile %s)" % tag


def _jsonable(o):
    """Plain JSON: numpy scalars and arrays to Python, tuples to lists, NaN and inf to null."""
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if hasattr(o, "tolist"):
        return _jsonable(o.tolist())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _unique_names(runs):
    seen = collections.Counter()
    for run in runs:
        seen[run.name] += 1
        if seen[run.name] > 1:
            run.name = "%s_%d" % (run.name, seen[run.name])


def build_runs(args):
    """Runs from the command line: positional run dirs / bags, plus one run of explicit bags."""
    runs = [R.load_run(p) for p in args.runs]
    if args.edge_bag or args.onboard_bag:
        bags = [(role, p) for role, p in (("edge", args.edge_bag), ("onboard", args.onboard_bag)) if p]
        warnings = []
        meta = R.load_yaml(args.run_yaml, warnings) if args.run_yaml else {}
        link = R.load_json(args.link_json, warnings) if args.link_json else None
        runs.append(R.Run(bags, name=args.name or "run", meta=meta, link=link,
                          source=os.path.dirname(os.path.abspath(bags[0][1])), warnings=warnings))
    elif args.name and len(runs) == 1:
        runs[0].name = args.name
    for run in runs:
        if args.settle is not None:
            run.meta["settle"] = args.settle
        if args.window is not None:
            t0 = run.t0()
            run.meta["eval_start"], run.meta["eval_end"] = t0 + args.window[0], t0 + args.window[1]
    _unique_names(runs)
    return runs


def main(argv=None):
    ap = argparse.ArgumentParser(prog="report", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="*", metavar="RUN", help="run directory (edge.bag, onboard.bag, link.json, run.yaml) or a single .bag")
    ap.add_argument("--out", required=True, help="output directory for report.md, metrics.json and the figures")
    ap.add_argument("--edge-bag", help="an edge bag, for a run given as files rather than a directory")
    ap.add_argument("--onboard-bag", help="an onboard bag (with --edge-bag or alone)")
    ap.add_argument("--link-json", help="link emulator counters for the --edge-bag/--onboard-bag run")
    ap.add_argument("--run-yaml", help="run metadata for the --edge-bag/--onboard-bag run")
    ap.add_argument("--name", help="label of the --edge-bag/--onboard-bag run (or of the single RUN)")
    ap.add_argument("--settle", type=float, help="seconds after the take-off hold before errors count (default %g)" % R.DEFAULT_SETTLE)
    ap.add_argument("--window", type=float, nargs=2, metavar=("START", "END"),
                    help="evaluation window in seconds after the end of the take-off hold (overrides run.yaml)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = ap.parse_args(argv)
    if not args.runs and not (args.edge_bag or args.onboard_bag):
        ap.error("give at least one RUN or --edge-bag/--onboard-bag")
    for p in args.runs + [p for p in (args.edge_bag, args.onboard_bag, args.link_json, args.run_yaml) if p]:
        if not os.path.exists(p):
            ap.error("no such file or directory: %s" % p)
    runs = build_runs(args)
    path = Report(runs, args.out, figures=not args.no_figures).build()
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
