"""The main job: the paper's two scenarios over the emulated 5G link, then the report.

Runs scenario 1 with and without the estimator and scenario 2 (ball thrown twice) at the
default link profile, then scenario 1 both ways at the other profiles (unless --quick), and
writes the report from the bags. Progress is printed while it runs; the last line printed is
the report's path.
"""
import argparse
import os
import subprocess
import sys
import time

from paced5g_sim.mission import run
from paced5g_sim.mission.plan import ensure_key, mission_runs

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", help="output directory (default results/mission/<date-time>)")
    ap.add_argument("--quick", action="store_true", help="only the three default-profile runs")
    ap.add_argument("--profile", default="default", help="link profile of the main runs")
    ap.add_argument("--predictor", default="rollout", choices=("rollout", "paper"))
    ap.add_argument("--solver", default="", help="optimizer solver (default: optimizer.yaml's)")
    ap.add_argument("--shape", default="fast_circle", help="reference shape (paper: circle, 125 s a lap)")
    ap.add_argument("--mismatch", default="", choices=("", "nominal", "realistic", "stress"),
                    help="the simulator's truth vs the controller's model (default: crazyflie.yaml's, realistic)")
    ap.add_argument("--only", nargs="*", help="run only these run names")
    args = ap.parse_args()
    out = args.out or os.path.join(ROOT, "results", "mission", time.strftime("%Y%m%d-%H%M%S"))
    os.makedirs(out, exist_ok=True)
    key = ensure_key(ROOT)
    runs = [r for r in mission_runs(args.quick, args.profile, args.predictor, args.solver, args.shape, args.mismatch)
            if not args.only or r.name in args.only]
    run_dirs = []
    for i, spec in enumerate(runs, 1):
        print("[mission] run %d/%d: %s (%s, estimator %s, observer %s, link %s, simulator %s)" % (
            i, len(runs), spec.name, spec.scenario, "on" if spec.compensation else "off",
            "on" if spec.disturbance else "off", spec.link_profile, spec.mismatch or "default"), flush=True)
        d = os.path.join(out, spec.name)
        run(spec, d, key, log=lambda s: print(s, flush=True))
        run_dirs.append(d)
    print("[mission] writing the report", flush=True)
    rep = os.path.join(out, "report")
    subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "report.py")] + run_dirs + ["--out", rep], check=True)
    print(os.path.join(rep, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
