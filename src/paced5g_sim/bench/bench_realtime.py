"""The mission's real-time benchmark: the default mission's scenario 1 on the idle machine and beside a busy loop.

Flies the default mission's ``s1_estimator`` run (paced5g_sim.mission.plan: scenario 1, the
faster circle, estimator on, default link profile, the realistic simulator; the whole simulation
on this machine) ``--runs`` times in each condition, the conditions alternating so that the
machine's drift falls on both alike:

- ``idle``: nothing else started by the benchmark;
- ``loaded``: one core's worth of unrelated load, a busy loop (``while True: pass``) at normal
  priority in a child process the benchmark starts before the run and always stops after it.

Per flight, from its bags and run.yaml through the report's metrics (paced5g_sim.report.metrics,
the same numbers the mission report prints): fallback steps and their causes, deadline misses,
odometry-to-command p50 / p99 (the edge nodes' timing marks when the run has them, else the bag
approximation; the table says which), the edge stack's CPU (the edge graph's processes, roscore
apart), the Euclidean RMS tracking error, and what else the machine ran meanwhile (its
/proc/stat minus the flight's processes: in the loaded condition the busy loop's ~100 % and
anything else; and the hypervisor's steal). The table shows the median of the runs with every
run's value, and the targets (issue 16): idle: fallback < 1 %, misses < 0.5 %, p50 <= 10 ms,
p99 <= 20 ms, edge <= 35 % of one core; loaded: fallback < 2 %, misses < 1 %, p99 <= 30 ms.
The table and the numbers go to RESULTS/realtime.md and realtime.json, each flight's run
directory (bags, logs, trace, run.yaml) to RESULTS/<condition>_<i>. A benchmark, not a test.

    flock /tmp/paced5g_flight.lock python src/paced5g_sim/bench/bench_realtime.py [--runs 3] [--check]
"""
import argparse
import json
import os
import signal
import statistics
import sys
import time
import traceback

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", ".."))
CONDITIONS = ("idle", "loaded")
BUSY_LOOP = "while True: pass"

# (metric, unit scale, digits, unit); the order of the table's rows
METRICS = (("fallback_share", 100, 2, " %"), ("deadline_miss_share", 100, 2, " %"), ("lat_p50", 1e3, 1, " ms"),
           ("lat_p99", 1e3, 1, " ms"), ("edge_cpu", 1, 1, " %"), ("rms_euc", 100, 2, " cm"), ("others_cpu", 1, 0, " %"),
           ("steal", 1, 0, " %"))
TITLES = {"fallback_share": "fallback steps", "deadline_miss_share": "deadline misses",
          "lat_p50": "odometry-to-command p50", "lat_p99": "odometry-to-command p99",
          "edge_cpu": "edge stack CPU (% of one core)", "rms_euc": "tracking RMS (Euclidean)",
          "others_cpu": "the machine's other load (% of one core)", "steal": "hypervisor steal (% of one core)"}


def targets():
    """condition -> {metric: (bound, strict)}: the metric must be < bound (strict) or <= bound."""
    from paced5g_sim.report import targets as TG

    return {"idle": {"fallback_share": (TG.TARGET_FALLBACK_SHARE, True),
                     "deadline_miss_share": (TG.TARGET_MISS_SHARE, True),
                     "lat_p50": (TG.TARGET_LAT_P50, False), "lat_p99": (TG.TARGET_LAT_P99, False),
                     "edge_cpu": (TG.TARGET_EDGE_CPU, False)},
            "loaded": {"fallback_share": (0.02, True), "deadline_miss_share": (0.01, True),
                       "lat_p99": (0.030, False)}}


def measure(run_dir):
    """One flight's numbers from its run directory, through the report's metrics."""
    from paced5g_sim.report import metrics as R

    run = R.load_run(run_dir)
    fb, ss, lat = R.fallback_summary(run), R.solver_summary(run), R.odom_to_command(run)
    cpu, tr, load = R.edge_cpu(run), R.tracking_rms(run), R.machine_load(run)
    return {"fallback_share": fb and fb["share"], "fallback": fb and fb["fallback"], "steps": fb and fb["steps"],
            "causes": dict(fb["causes"]) if fb else {},
            "deadline_miss_share": ss and ss["deadline_miss_share"],
            "lat_p50": lat and lat["p50"], "lat_p99": lat and lat["p99"], "lat_source": lat and lat["kind"],
            "edge_cpu": cpu and cpu["edge"], "edge_master_cpu": cpu and cpu["master"],
            "edge_processes": cpu and cpu["processes"], "rms_euc": tr and tr["euc"],
            "others_cpu": load and load["others"], "steal": load and load["steal"]}


def median(values):
    vals = [v for v in values if v is not None]
    return statistics.median(vals) if vals else None


def summarize(flights):
    """condition -> {metric: median}, plus "causes" (summed over the runs), "steps" (summed) and
    "lat_source" (the latency's sources). ``flights``: [(condition, measure() or None)]."""
    out = {}
    for cond in dict.fromkeys(c for c, _ in flights):
        ms = [m for c, m in flights if c == cond and m]
        s = {key: median(m[key] for m in ms) for key, *_ in METRICS}
        causes = {}
        for m in ms:
            for c, k in m["causes"].items():
                causes[c] = causes.get(c, 0) + k
        s.update(runs=len(ms), causes=causes, steps=sum(m["steps"] or 0 for m in ms),
                 lat_source="/".join(sorted({m["lat_source"] for m in ms if m["lat_source"]})) or "n/a")
        out[cond] = s
    return out


def _met(v, bound, strict):
    return v is not None and (v < bound if strict else v <= bound)


def verdicts(summary, bounds=None):
    """[(condition, metric, median, bound, met)] for every target; a metric not measured misses."""
    return [(cond, key, summary[cond].get(key), bound, _met(summary[cond].get(key), bound, strict))
            for cond, tg in (bounds or targets()).items() if cond in summary
            for key, (bound, strict) in tg.items()]


def _num(v, scale, digits, unit):
    return "n/a" if v is None else "%.*f%s" % (digits, scale * v, unit)


def table(flights, summary, bounds=None):
    """The Markdown table: per metric and condition the median (every run's value), target and met."""
    from paced5g_sim.report.loop import causes_text

    bounds = bounds or targets()
    conds = list(summary)
    lines = ["| metric |" + "".join(" %s: median (runs) | target | met |" % c for c in conds),
             "|---|" + "---|---|---|" * len(conds)]
    for key, scale, digits, unit in METRICS:
        cells = []
        for c in conds:
            runs = [m[key] if m else None for cc, m in flights if cc == c]
            cells.append("%s (%s)" % (_num(summary[c][key], scale, digits, unit),
                                      ", ".join(_num(v, scale, digits, "") for v in runs)))
            bound, strict = bounds.get(c, {}).get(key, (None, None))
            cells += ["", ""] if bound is None else [
                "%s %s" % ("<" if strict else "<=", _num(bound, scale, digits, unit)),
                "yes" if _met(summary[c][key], bound, strict) else "**no**"]
        lines.append("| %s | %s |" % (TITLES[key], " | ".join(cells)))
    for title, cell in (("fallback causes (all runs)", lambda s: "%s of %d steps" % (causes_text(s["causes"]), s["steps"])),
                        ("latency from", lambda s: s["lat_source"])):
        lines.append("| %s | %s |" % (title, " | ".join("%s |  | " % cell(summary[c]) for c in conds)))
    return lines


BUSY_MACHINE = 25.0   # [% of one core] other load beyond which an "idle" flight was not idle


def notes(summary):
    """Warnings about the conditions themselves: an idle condition timed on a busy machine."""
    others = (summary.get("idle") or {}).get("others_cpu")
    if others is not None and others > BUSY_MACHINE:
        return ["note: in the idle condition the rest of the machine used %.0f %% of a core (median; its other "
                "users, not this benchmark): the idle numbers were measured on a busy machine" % others]
    return []


def start_load(log_dir):
    """The loaded condition's busy loop: one core's worth, normal priority, its own session."""
    from paced5g_sim.mission import procs

    return procs.start([sys.executable, "-c", BUSY_LOOP], dict(os.environ), os.path.join(log_dir, "busy_loop.log"))


def fly(cond, i, spec, results, key):
    """One flight of ``spec`` in condition ``cond``; (its numbers or None, error text or None)."""
    from paced5g_sim.mission import procs, run

    run_dir = os.path.join(results, "%s_%d" % (cond, i))
    os.makedirs(run_dir, exist_ok=True)
    load = start_load(run_dir) if cond == "loaded" else None
    try:
        run(spec, run_dir, key, log=lambda m: print(m, flush=True))
    except Exception as e:  # noqa: BLE001 - one failed flight must not stop the table
        traceback.print_exc()
        return None, "%s: %s" % (type(e).__name__, e)
    finally:
        if load is not None:
            procs.stop(load)
    return measure(run_dir), None


def main(argv=None):
    from paced5g_sim.mission.plan import ensure_key, mission_run

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3, help="flights per condition (default 3; the table shows medians)")
    ap.add_argument("--conditions", default=",".join(CONDITIONS), help="comma-separated: idle, loaded")
    ap.add_argument("--results", default=os.path.join(ROOT, "results", "bench_realtime", time.strftime("%Y%m%d-%H%M%S")),
                    help="directory for the table, the JSON and a run directory per flight "
                         "(default results/bench_realtime/<date-time>)")
    ap.add_argument("--solver", default="", help="optimizer solver (default: optimizer.yaml's)")
    ap.add_argument("--check", action="store_true", help="exit 1 when a median misses a target")
    args = ap.parse_args(argv)
    conds = [c.strip() for c in args.conditions.split(",") if c.strip()]
    if not conds or any(c not in CONDITIONS for c in conds) or args.runs < 1:
        ap.error("--conditions takes idle and/or loaded, --runs at least 1")
    # SIGTERM ends the flight in progress cleanly: SystemExit unwinds through the runner's process
    # group and the busy loop's finally, which stop every process started here
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    os.makedirs(args.results, exist_ok=True)
    key = ensure_key(ROOT)
    spec = mission_run("s1_estimator", solver=args.solver)
    head = "# bench_realtime: %s, %d cores, load average %s at the start, %s x %d runs of the mission's %s" % (
        os.uname().nodename, os.cpu_count(), " ".join("%.2f" % a for a in os.getloadavg()), "/".join(conds),
        args.runs, spec.name)
    print(head, flush=True)
    t0 = time.monotonic()
    flights, errors = [], []
    for i in range(1, args.runs + 1):
        for cond in conds:   # alternating: the machine's drift falls on both conditions alike
            print("[bench_realtime] %s run %d/%d" % (cond, i, args.runs), flush=True)
            m, err = fly(cond, i, spec, args.results, key)
            flights.append((cond, m))
            if err:
                errors.append("%s run %d: %s" % (cond, i, err))
    summary = summarize(flights)
    tail = "# %.0f s; load average %s at the end" % (time.monotonic() - t0,
                                                    " ".join("%.2f" % a for a in os.getloadavg()))
    text = "\n".join([head, tail, ""] + table(flights, summary) + [""] + notes(summary)
                     + ["error: " + e for e in errors])
    print("\n" + text, flush=True)
    with open(os.path.join(args.results, "realtime.md"), "w") as f:
        f.write(text + "\n")
    checks = verdicts(summary)
    with open(os.path.join(args.results, "realtime.json"), "w") as f:
        json.dump({"header": head, "flights": flights, "summary": summary, "errors": errors,
                   "targets": [list(v) for v in checks]}, f, indent=1, default=str)
    ok = not errors and all(v[-1] for v in checks)
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
