"""The `report` command: paper Table II for our runs, summary numbers against the targets, figures.

    scripts/report.py RUN_DIR [RUN_DIR | BAG ...] --out DIR
    scripts/report.py --edge-bag edge.bag --onboard-bag onboard.bag [--link-json J] [--run-yaml Y] --out DIR

From bags alone (no master). Runs are grouped by link profile; within a group the scenario 1
runs with and without the estimator fill Table II and the scenario 2 runs the obstacle
section. Writes DIR/report.md, DIR/metrics.json and the PNG figures, and prints the path of
report.md. Anything that cannot be computed (a missing topic, no ground truth) is listed
under "Not computed" instead of failing. Run directory layout and run.yaml schema: see
:mod:`paced5g_sim.report.run`.
"""
from __future__ import annotations

import argparse
import collections
import os
import sys

from paced5g_sim.report.build import Report
from paced5g_sim.report.run import DEFAULT_SETTLE, Run, load_json, load_run, load_yaml


def _unique_names(runs):
    seen = collections.Counter()
    for run in runs:
        seen[run.name] += 1
        if seen[run.name] > 1:
            run.name = "%s_%d" % (run.name, seen[run.name])


def build_runs(args):
    """Runs from the command line: positional run dirs / bags, plus one run of explicit bags."""
    runs = [load_run(p) for p in args.runs]
    if args.edge_bag or args.onboard_bag:
        bags = [(role, p) for role, p in (("edge", args.edge_bag), ("onboard", args.onboard_bag)) if p]
        warnings = []
        meta = load_yaml(args.run_yaml, warnings) if args.run_yaml else {}
        link = load_json(args.link_json, warnings) if args.link_json else None
        runs.append(Run(bags, name=args.name or "run", meta=meta, link=link,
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


def _parser():
    ap = argparse.ArgumentParser(prog="report", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="*", metavar="RUN", help="run directory (edge.bag, onboard.bag, link.json, run.yaml) or a single .bag")
    ap.add_argument("--out", required=True, help="output directory for report.md, metrics.json and the figures")
    ap.add_argument("--edge-bag", help="an edge bag, for a run given as files rather than a directory")
    ap.add_argument("--onboard-bag", help="an onboard bag (with --edge-bag or alone)")
    ap.add_argument("--link-json", help="link emulator counters for the --edge-bag/--onboard-bag run")
    ap.add_argument("--run-yaml", help="run metadata for the --edge-bag/--onboard-bag run")
    ap.add_argument("--name", help="label of the --edge-bag/--onboard-bag run (or of the single RUN)")
    ap.add_argument("--settle", type=float, help="seconds after the take-off hold before errors count (default %g)" % DEFAULT_SETTLE)
    ap.add_argument("--window", type=float, nargs=2, metavar=("START", "END"),
                    help="evaluation window in seconds after the end of the take-off hold (overrides run.yaml)")
    ap.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    ap.add_argument("--batch", help="bench_throws.py's --json output: its statistics become a section")
    return ap


def main(argv=None):
    ap = _parser()
    args = ap.parse_args(argv)
    if not args.runs and not (args.edge_bag or args.onboard_bag):
        ap.error("give at least one RUN or --edge-bag/--onboard-bag")
    for p in args.runs + [p for p in (args.edge_bag, args.onboard_bag, args.link_json, args.run_yaml, args.batch) if p]:
        if not os.path.exists(p):
            ap.error("no such file or directory: %s" % p)
    batch = None
    if args.batch:
        warnings = []
        batch = load_json(args.batch, warnings)
        if batch is None:
            ap.error("cannot read --batch %s: %s" % (args.batch, "; ".join(warnings)))
    path = Report(build_runs(args), args.out, figures=not args.no_figures, batch=batch).build()
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
