"""The report's Markdown: one function per section, from the metrics the build collected.

Every function returns a list of lines; ``metrics`` is {run name: the dict of
:func:`paced5g_sim.report.build.run_metrics`}.
"""
from __future__ import annotations

import os

from paced5g_sim.report import loop as L
from paced5g_sim.report.fmt import met, num
from paced5g_sim.report.targets import PAPER_TABLE2, ROW_TITLES, first_euc, target_table

INTRO = ("Computed from the recorded bags alone (no ROS master). Errors are actual minus reference at the same "
         "time; the estimation error compares each PredictedState with the truth at measurement_stamp + tau "
         "(docs/interfaces.md). Euc RMS is sqrt(mean |e|^2); the paper's \"Euc\" column is below the RMS "
         "combination of its own per-axis values (sqrt(4.46^2+3.75^2+0.90^2) = 5.90, not 5.70), so it is "
         "probably the mean distance, shown here as \"mean distance\". A fallback step is %s; its cause is "
         "MpcDiagnostics.status (timeout: the answer later than the time budget; busy: the previous call still "
         "running; stale: no fresh state; failure: the optimizer answered, unusably; any other status by its "
         "name). The edge stack's CPU is the sum over the edge graph's processes (its roscore apart)." % L.DEFINITION)
KIND_TEXT = {"with": "estimator on", "without": "estimator off", "obstacle": "obstacle thrown",
             "unknown": "estimator on/off unknown"}


def _ms(x, digits=1):
    return num(x, 1e3, digits, " ms")


def runs_table(runs, metrics):
    md = ["| run | scenario | estimator | predictor | link profile | simulator mismatch | solver | actual position | source |",
          "|---|---|---|---|---|---|---|---|---|"]
    for run in runs:
        m = metrics[run.name]
        md.append("| %s | %d | %s | %s | %s | %s | %s | %s | `%s` |" % (
            run.name, m["scenario"], {True: "on", False: "off"}.get(m["compensation"], "n/a"), m["predictor"] or "n/a",
            m["link_profile"] or "n/a", m.get("mismatch") or "n/a", m["solver"] or "n/a", m["actual"] or "n/a",
            run.source))
    return md


def table2(runs, metrics):
    """Paper Table II next to our runs of one link profile group."""
    lines = ["| controller | source | x (cm) | y (cm) | z (cm) | Euc RMS (cm) | mean distance (cm) | samples |",
             "|---|---|---|---|---|---|---|---|"]
    for kind in ("with", "without", "estimation"):
        p = PAPER_TABLE2[kind]
        lines.append("| %s | paper (hardware) | %.2f | %.2f | %.2f | %.2f | | |" % (ROW_TITLES[kind], p["x"], p["y"], p["z"], p["euc"]))
        key = "estimation" if kind == "estimation" else "tracking"
        for run in [r for r in runs if r.kind == ("with" if kind == "estimation" else kind)]:
            v = metrics[run.name][key]
            if v is None:
                lines.append("| %s | ours: %s | n/a | n/a | n/a | n/a | n/a | 0 |" % (ROW_TITLES[kind], run.name))
                continue
            lines.append("| %s | ours: %s | %s | %s | %s | %s | %s | %d |" % (
                ROW_TITLES[kind], run.name, num(v["x"], 100), num(v["y"], 100), num(v["z"], 100),
                num(v["euc"], 100), num(v["mean_euc"], 100), v["n"]))
    return lines


def profiles(groups, metrics):
    """One row per link profile: delay, Euclidean RMS with / without, their ratio, estimation."""
    lines = ["| link profile | tau_hat (ms) | link mean (ms) | with estimator Euc (cm) | without Euc (cm) | "
             "without / with | estimation Euc (cm) |", "|---|---|---|---|---|---|---|"]
    for tag, runs in groups.items():
        w, wo = first_euc(runs, metrics, "with", "tracking"), first_euc(runs, metrics, "without", "tracking")
        est = first_euc(runs, metrics, "with", "estimation")
        delays = [metrics[r.name]["delay"] for r in runs]
        tau = next((d["tau_hat_final"] for d in delays if "tau_hat_final" in d), None)
        link = next((d["link"]["closed_loop"] for d in delays if d["link"]["closed_loop"]), None)
        lines.append("| %s | %s | %s | %s | %s | %s | %s |" % (
            tag, num(tau, 1e3, 1), num(link, 1e3, 1), num(w, 100), num(wo, 100),
            "%.1fx" % (wo / w) if (w and wo is not None) else "n/a", num(est, 100)))
    return lines


def _run_header(m):
    w = m["window"]
    return ["- scenario %d, %s; predictor %s; solver %s; link profile %s" % (
                m["scenario"], KIND_TEXT[m["kind"]], m["predictor"] or "n/a", m["solver"] or "n/a",
                m["link_profile"] or "n/a"),
            "- evaluation window: %s s to %s s after the take-off hold (absolute %s to %s); actual position from %s" % (
                num(None if w[0] is None else w[0] - m["t0"]), num(None if w[1] is None else w[1] - m["t0"]),
                num(w[0], digits=3), num(w[1], digits=3), m["actual"] or "n/a")]


def _error_lines(m):
    out = []
    tr, es, oe = m["tracking"], m["estimation"], m["obstacle_estimation"]
    if tr:
        out.append("- tracking RMS x/y/z/Euc: %s / %s / %s / %s cm, max %s cm; mean height error %s cm" % (
            num(tr["x"], 100), num(tr["y"], 100), num(tr["z"], 100), num(tr["euc"], 100), num(tr["max_euc"], 100),
            num(tr.get("mean_z"), 100, 2)))
    d = m.get("disturbance")
    if d:
        out.append("- disturbance estimate d (mean over the window) x/y/z: %s / %s / %s m/s^2, std %s / %s / %s; "
                   "frozen %.1f %% of %d predictions" % tuple(
                       [num(v, digits=3) for v in d["mean"]] + [num(v, digits=3) for v in d["std"]]
                       + [100.0 * d["frozen_share"], d["n"]]))
    if es:
        out.append("- UAV estimation RMS x/y/z/Euc: %s / %s / %s / %s cm (%d predictions)" % (
            num(es["x"], 100, 3), num(es["y"], 100, 3), num(es["z"], 100, 3), num(es["euc"], 100, 3), es["n"]))
    if oe:
        out.append("- obstacle estimation RMS Euc: %s cm (%d predictions)" % (num(oe["euc"], 100, 2), oe["n"]))
    return out


def _delay_lines(d):
    out = []
    link = d["link"]
    if "tau_new" in d and d["tau_new"]:
        tn = d["tau_new"]
        out.append("- delay (%s, %d samples, %d rejected): tau_hat %s at the end; tau_new mean %s, p50 %s, p99 %s, max %s" % (
            d["method"] or "?", d["samples"], d["rejected"], _ms(d["tau_hat_final"]),
            _ms(tn["mean"]), _ms(tn["p50"]), _ms(tn["p99"]), _ms(tn["max"])))
    if d.get("changes"):
        out.append("- delay changes followed by the change detector: %d" % d["changes"])
    co = d.get("clock_offset")
    if co:
        out.append("- onboard clock offset (onboard - edge, from the loop-backs): %s at the end (+- %s), range %s .. %s; "
                   "synced for %.0f %% of the delay samples" % (_ms(co["final"]), _ms(co["error"]), _ms(co["min"]),
                                                                _ms(co["max"]), 100.0 * co["synced_share"]))
    elif "tau_new" in d:
        out.append("- onboard clock offset: not estimated (no loop-back carried the drone's clock)")
    if link["closed_loop"] is not None:
        out.append("- link emulator (%s): true mean delay down %s + up %s = %s" % (
            link["profile"] or "?", _ms(link["down"]), _ms(link["up"]), _ms(link["closed_loop"])))
    return out


def _command_lines(c):
    out = []
    for key, what in (("edge", "cmd_stamped sent (edge stamps)"), ("onboard", "cmd_stamped received onboard")):
        r = c.get(key)
        if r:
            out.append("- %s: %s mean, 1 s bins %s to %s, largest gap %s" % (
                what, num(r["mean"], 1, 2, " Hz"), num(r["bin_min"], 1, 0), num(r["bin_max"], 1, 0, " Hz"),
                _ms(r["max_gap"], 0)))
    for key, what in (("lost_down", "commands that never arrived onboard"),
                      ("lost_loopback", "commands that never came back as cmd_old")):
        if key in c:
            out.append("- %s: %.2f%%" % (what, 100 * c[key]))
    return out


def _solver_lines(ss, lat, fb=None):
    out = []
    if ss:
        st = ss["solve_time"]
        out.append("- solver %s: solve time p50 %s, p95 %s, p99 %s, max %s; deadline misses %d of %d; success %.1f%%; modes %s" % (
            ss["solver"] or "?", _ms(st["p50"], 2), _ms(st["p95"], 2), _ms(st["p99"], 2),
            _ms(st["max"], 2), ss["deadline_missed"], ss["steps"], 100 * ss["success_share"],
            ", ".join("%s %d" % kv for kv in sorted(ss["modes"].items()))))
    if fb:
        out.append("- fallback steps: %d of %d (%.2f%%); causes: %s" % (
            fb["fallback"], fb["steps"], 100 * fb["share"], L.causes_text(fb["causes"])))
    if lat:
        out.append("- odometry arrival to command recorded, at the edge: p50 %s, p99 %s, max %s" % (
            _ms(lat["p50"]), _ms(lat["p99"]), _ms(lat["max"])))
    return out


def _counter_lines(counters):
    """The real-time path's nodes' own counters, as they last published them."""
    return ["- %s counters (cumulative, last /diagnostics; zeros left out): %s" % (
        node, ", ".join("%s %s" % kv for kv in sorted(values.items())) or "none")
        for node, values in sorted((counters or {}).items())]


def _trace_lines(tr):
    """The trace marks' end-to-end latency and a table of its hops (paced5g_control.latency's)."""
    if not tr:
        return []
    e2e = tr["end_to_end"]
    out = ["- odometry-to-command from the edge nodes' timing marks (edge tunnel odom_rx -> cmd_out, %d steps): %s" % (
        tr["steps"], "p50 %s, p99 %s, max %s (%d joined)" % (_ms(e2e["p50"]), _ms(e2e["p99"]), _ms(e2e["max"]), e2e["n"])
        if e2e else "n/a (marks missing)")]
    out += ["", "| hop | p50 (ms) | p99 (ms) | mean (ms) | samples |", "|---|---|---|---|---|"]
    for name, h in tr["hops"].items():
        out.append("| %s | %s | %s | %s | %d |" % (name, num(h["p50"], 1e3, 2), num(h["p99"], 1e3, 2),
                                                   num(h["mean"], 1e3, 2), h["count"]))
    return out


def _throw_table(m):
    if not m["throws"]:
        return []
    r_s, r_d, t0 = m["r_s"], m["r_d"], m["t0"]
    out = ["", "| throw | launch (s) | ball gone (s) | closest (s) | min distance (cm) | >= r_d | >= r_s + r_d | recovery (s) "
           "| per ball: closest (cm) | prediction error from the 3rd sample p50 / p95 / max (cm) | active: max error (cm) |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]
    for i, th in enumerate(m["throws"]):
        dmin = th["min_distance"]
        balls = th.get("balls") or []
        out.append("| %d | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            i + 1, num(th["launch"] - t0), num(th["end"] - t0),
            num(None if th["t_min"] is None else th["t_min"] - t0), num(dmin, 100, 1),
            met(None if dmin is None or r_d is None else dmin >= r_d),
            met(None if dmin is None or r_d is None or r_s is None else dmin >= r_s + r_d),
            "not recovered" if th.get("recovery") is None else num(th["recovery"]),
            ", ".join("%d: %s" % (b["id"], num(b["min_distance"], 100, 1)) for b in balls) or "n/a",
            ", ".join("%d: %s" % (b["id"], _pred_cell(b["prediction"])) for b in balls) or "n/a",
            ", ".join("%d: %s" % (b["id"], num((b["prediction"] or {}).get("active_max"), 100, 1)) for b in balls)
            or "n/a"))
    out.append("")
    out.append("Recovery: from the closest approach until the error stays below 10 cm (until the next throw, at most 5 s). "
               "r_s = %s m, r_d = %s m. Per ball: the obstacle_<i> id; prediction error against the ball's true "
               "position at the instant each prediction is for (obstacles/predicted_state), from each track's 3rd "
               "sample while the ball flies; active: every prediction the NMPC was to avoid (a landed ball's "
               "resting point counts)." % (num(r_s), num(r_d)))
    return out


def _pred_cell(p):
    f = (p or {}).get("from_3rd")
    if not f:
        return "n/a"
    return "%s / %s / %s" % (num(f["p50"], 100, 2), num(f["p95"], 100, 2), num(f["max"], 100, 2))


def batch_section(batch):
    """bench_throws.py's statistics per closed-loop delay (its --json), as the report's table."""
    if not batch:
        return []
    keys = sorted(batch, key=float)
    S = [batch[k]["stats"] for k in keys]

    def pct(x):
        return num(None if x is None else 100.0 * x, 1, 1, " %")

    def c(d, q):
        return num((d or {}).get(q), 100, 1)

    rows = [("throws (pairs) / unavoidable by the bound", lambda s: "%d (%d) / %d" % (s["throws"], s["pairs"],
                                                                                       s["unavoidable"])),
            ("avoidable kept >= r_d", lambda s: pct(s["avoidable_kept_r_d"])),
            ("avoidable kept >= r_s + r_d", lambda s: pct(s["avoidable_kept_r_s_r_d"])),
            ("avoidable closest min / p1 / p5 / median (cm)", lambda s: " / ".join(
                c(s["avoidable_closest"], q) for q in ("min", "p1", "p5", "p50"))),
            ("recovery p50 / p95 / max (s), not recovered", lambda s: "%s / %s / %s, %d" % (
                num(s["recovery"]["p50"]), num(s["recovery"]["p95"]), num(s["recovery"]["max"]), s["not_recovered"])),
            ("prediction error from the 3rd sample p50 / p95 / max (cm)", lambda s: " / ".join(
                c(s["pred_from_3rd"], q) for q in ("p50", "p95", "max"))),
            ("active predictions: max error (cm)", lambda s: c(s["pred_active"], "max"))]
    out = ["", "## Throw batch (bench_throws.py)", "",
           "| | " + " | ".join("%s ms" % k for k in keys) + " |", "|---|" + "---|" * len(keys)]
    out += ["| %s | %s |" % (name, " | ".join(f(s) for s in S)) for name, f in rows]
    return out


def run_details(run, m):
    """The "Per run" subsection of one run."""
    return (["### %s" % run.name, ""] + _run_header(m) + _error_lines(m) + _delay_lines(m["delay"])
            + _command_lines(m["commands"]) + _solver_lines(m["solver_stats"], m["edge_latency"], m.get("fallback"))
            + _counter_lines(m.get("counters")) + _trace_lines(m.get("trace_latency")) + _throw_table(m))


def _resource_summary(runs):
    md = ["", "## CPU and memory per process", "",
          "CPU over the flight in %% of one core (the machine has %d); peak RSS since the process "
          "started. The edge stack is `edge/*`, the edge graph's launch (its five nodes and roslaunch); "
          "its master (`roscore_edge/*`, when the runner started it) is shown apart. \"Others\" is what the "
          "rest of the machine used meanwhile (its /proc/stat minus this run's processes; steal: its "
          "hypervisor's): a run timed beside a large one was timed on a busy machine." % os.cpu_count(),
          "", "| run | edge stack CPU % | edge roscore CPU % | edge peak RSS sum (MiB) | all CPU % | others CPU % "
          "| steal % | busiest processes |", "|---|---|---|---|---|---|---|---|"]
    for run in runs:
        rows = [r for r in run.meta["resources"] if isinstance(r, dict)]
        edge = [r for r in rows if str(r.get("process", "")).startswith((L.EDGE_PREFIX, L.MASTER_PREFIX))]
        cpu = L.edge_cpu(rows) or {"edge": 0.0, "master": 0.0}
        top = sorted(rows, key=lambda r: -float(r.get("cpu_percent", 0)))[:4]
        load = L.machine_load(run.meta.get("machine"), rows) or {}
        md.append("| %s | %.1f | %.1f | %.0f | %.1f | %s | %s | %s |" % (
            run.name, cpu["edge"], cpu["master"],
            sum(float(r.get("rss_peak_mib", 0)) for r in edge),
            sum(float(r.get("cpu_percent", 0)) for r in rows), num(load.get("others"), digits=1),
            num(load.get("steal"), digits=1),
            ", ".join("%s %.0f%%" % (r.get("process"), float(r.get("cpu_percent", 0))) for r in top)))
    return md


def resources(runs):
    """CPU and peak memory per process, as the mission runner measured them (run.yaml)."""
    runs = [r for r in runs if isinstance(r.meta.get("resources"), list) and r.meta["resources"]]
    if not runs:
        return []
    md = _resource_summary(runs)
    run = runs[0]
    md += ["", "Per process, %s:" % run.name, "", "| process | CPU % | peak RSS (MiB) |", "|---|---|---|"]
    for r in run.meta["resources"]:
        if isinstance(r, dict):
            md.append("| %s | %s | %s |" % (r.get("process"), r.get("cpu_percent"), r.get("rss_peak_mib")))
    return md


def document(runs, groups, metrics, fig_paths, missing, batch=None):
    """The whole report.md as lines. ``groups``: {link profile: [runs]}; ``fig_paths``:
    [(caption, file name)]; ``missing``: {run name or "figures": [what was not computed]}."""
    md = ["# PACED-5G mission report", "", INTRO, "", "## Runs", ""] + runs_table(runs, metrics)
    for tag, group in groups.items():
        md += ["", "## Table II: position tracking, link profile %s" % tag, ""] + table2(group, metrics)
        targets = target_table(group, metrics)
        if targets:
            md += ["", "### Targets, link profile %s" % tag, ""] + targets
    if len(groups) > 1:
        md += ["", "## Across link profiles (where compensation stops being enough)", ""] + profiles(groups, metrics)
    md += ["", "## Per run"]
    for run in runs:
        md += [""] + run_details(run, metrics[run.name])
    md += resources(runs)
    md += batch_section(batch)
    if fig_paths:
        md += ["", "## Figures"]
        for caption, fname in fig_paths:
            md += ["", "### %s" % caption, "", "![%s](%s)" % (caption, fname)]
    missing = [(k, v) for k, v in missing.items() if v]
    if missing:
        md += ["", "## Not computed", ""]
        for name, items in missing:
            md += ["- %s: %s" % (name, item) for item in items]
    return md
