"""The issue's fault table: one short simulated flight per fault, judged against its targets.

Each row (paced5g_sim.mission.faults.ROWS) is a mission run of its own: scenario 1 (the faster
circle), estimator on, the realistic simulator preset, the default link; take-off hold 4 s, the
fault 10 s after the loop went live, 18 s more. Per row: the largest deviation of the ground
truth from the reference in effect after take-off, floor contact, whether the onboard failsafe
engaged (arbiter/mode; "?" when the onboard tunnel does not publish it), the longest time the
drone got no command after the fault, the time from the fault until the error stays below
10 cm, and the RMS from then on (paced5g_sim.mission.fault_eval). Targets: no floor contact and
no deviation above 50 cm (a kill the failsafe lands: a landing within 30 cm of its hold point);
every kill of an edge process back within 10 cm in 5 s; a delay step's RMS <= 5 cm during it.

Prints the table in Markdown, writes it with the numbers to RESULTS/faults.md and faults.json,
and keeps each row's run directory (bags, logs, run.yaml) under RESULTS/<row>. A benchmark, not
a test: CI does not run it (the rostests fault_*.test fly three rows).

    python src/paced5g_sim/bench/bench_faults.py [--rows kill_mpc,delay_step] [--results DIR] [--check]
"""
import argparse
import json
import multiprocessing
import os
import signal
import sys
import time
import traceback

import yaml


def fly_row(job):
    """One row: (name, result dict)."""
    from paced5g_sim.mission import fault_eval
    from paced5g_sim.mission import faults as F

    name, results, key, fault_at, after, judge_only = job
    r = F.row(name)
    run_dir = os.path.join(results, name)
    res = {"fault": name, "doc": r.doc, "judged": F.judged_as(r)}
    t0 = time.monotonic()
    try:
        if judge_only:
            with open(os.path.join(run_dir, "run.yaml")) as f:
                meta = yaml.safe_load(f)
        else:
            meta = F.fly(r, run_dir, key, log=lambda m: print(m, flush=True), fault_at=fault_at, after=after)
        t_fault = F.fault_wall_time(meta, fault_at)
        data = fault_eval.load(run_dir)
        m = fault_eval.evaluate(data, meta["live_wall_time"] + F.HOLD, t_fault, meta["end_wall_time"], F.duration(r))
        res.update(metrics=m, targets=fault_eval.targets(res["judged"], m),
                   restarts=meta.get("restarts", []), ended=meta.get("ended", []), events=meta.get("events", []))
    except Exception as e:  # noqa: BLE001 - one broken row must not stop the table
        res["error"] = "%s: %s" % (type(e).__name__, e)
        traceback.print_exc()
    res["wall"] = time.monotonic() - t0
    return name, res


def _cm(x):
    return "-" if x is None else "%.1f" % (100 * x)


def _s(x, never="never"):
    return never if x is None else "%.1f" % x


def table(results):
    lines = ["| fault | max dev [cm] | floor contact | failsafe | no command for [s] | recovered after [s] | "
             "RMS after [cm] | RMS during [cm] | targets met | notes |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, res in results:
        if "error" in res:
            lines.append("| %s | - | - | - | - | - | - | - | **error** | %s |" % (res["doc"], res["error"]))
            continue
        m = res["metrics"]
        fs = "?" if m["failsafe"] is None else ("yes (%s)" % ", ".join(m["failsafe_phases"]) if m["failsafe"]
                                                else "no")
        floor = "no" if m["floor_contact"] is None else "yes, %+.1f s" % m["floor_contact"]
        if m["landing"] is not None:
            floor += " (%.0f cm from the hold point, %.2f m/s)" % (100 * m["landing"], m["touchdown_speed"])
        missed = ["%s (%s)" % (t, v) for _, t, v, ok in res["targets"] if not ok]
        notes = ["missed: " + "; ".join(missed)] if missed else []
        if m["reference_unknown"] > 0.1:
            notes.append("reference unknown for %.1f s" % m["reference_unknown"])
        if m["reference_jumps"]:
            notes.append("the reference jumped " + ", ".join("%.0f cm at %+.1f s" % (100 * j, t)
                                                         for t, j in m["reference_jumps"][:4]))
        if res.get("judged") == "delay":
            notes.append("tau_hat followed the step in %s up, %s down" % tuple(
                "never" if x is None else "%.2f s" % x for x in (m.get("delay_follow_up"), m.get("delay_follow_down"))))
        if m.get("thrust_both_limits") is not None and res.get("judged") == "delay":
            notes.append("thrust at both limits" if m["thrust_both_limits"] else "thrust never at both limits")
        notes += ["%s restarted" % x["name"] for x in res["restarts"]]
        notes += ["%s ended (%s)" % (x["name"], x["returncode"]) for x in res["ended"]]
        lines.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            res["doc"], "-" if m["max_deviation"] is None else "%.1f (%+.1f s)" % (
                100 * m["max_deviation"], m["max_deviation_at"]), floor, fs, _s(m["command_gap"], "-"), _s(m["recovery"]),
            _cm(m["rms_after"]), _cm(m["rms_during"]), "**no**" if missed else "yes", "; ".join(notes)))
    return "\n".join(lines)


def main(argv=None):
    from paced5g_sim.mission import faults as F
    from paced5g_tunnel.keyfile import write_key_file

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", default=",".join(F.ROWS), help="comma-separated rows (default: all): %s"
                    % ", ".join(F.ROWS))
    ap.add_argument("--results", default=os.path.join(os.getcwd(), "bench_faults"),
                    help="directory for the table, the JSON and a run directory per row")
    ap.add_argument("--jobs", type=int, default=1, help="flights side by side (default 1: on 2 cores two "
                                                        "flights distort each other's timing)")
    ap.add_argument("--fault-at", type=float, default=F.FAULT_AT, help="[s] after the loop went live")
    ap.add_argument("--after", type=float, default=F.AFTER, help="[s] flown after the fault")
    ap.add_argument("--check", action="store_true", help="exit 1 when a row misses a target")
    ap.add_argument("--judge-only", action="store_true",
                    help="fly nothing: judge the run directories already in RESULTS again")
    args = ap.parse_args(argv)
    # SIGTERM (and SIGINT, which a background job ignores) end the flight in progress cleanly:
    # SystemExit unwinds through the runner's process group, which stops every process it started
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    names = [n.strip() for n in args.rows.split(",") if n.strip()]
    for n in names:
        try:
            F.row(n)   # an unknown row is an error before anything flies
        except ValueError as e:
            ap.error(str(e))
    os.makedirs(args.results, exist_ok=True)
    key = os.path.join(args.results, "tunnel.key")
    write_key_file(key, force=True)
    head = "# bench_faults: %s, load average %s at the start, %d rows, fault at live + %.0f s, %.0f s after, %s" % (
        os.uname().nodename, " ".join("%.2f" % a for a in os.getloadavg()), len(names), args.fault_at, args.after,
        "judged again from the run directories in %s" % args.results if args.judge_only else
        "%d job%s" % (args.jobs, "" if args.jobs == 1 else "s"))
    print(head, flush=True)
    t0 = time.monotonic()
    jobs = [(n, args.results, key, args.fault_at, args.after, args.judge_only) for n in names]
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
            results = dict(pool.imap_unordered(fly_row, jobs))
    else:
        results = dict(fly_row(j) for j in jobs)
    ordered = [(n, results[n]) for n in names]
    tail = "# %.0f s; load average %s at the end" % (time.monotonic() - t0,
                                                    " ".join("%.2f" % a for a in os.getloadavg()))
    text = "\n".join([head, tail, "", table(ordered)])
    print("\n" + text)
    with open(os.path.join(args.results, "faults.md"), "w") as f:
        f.write(text + "\n")
    with open(os.path.join(args.results, "faults.json"), "w") as f:
        json.dump({"header": head, "rows": [res for _, res in ordered]}, f, indent=1, default=str)
    ok = all("error" not in res and all(met for _, _, _, met in res["targets"]) for _, res in ordered)
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
