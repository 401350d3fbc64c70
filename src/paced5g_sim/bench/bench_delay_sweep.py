"""Tracking error against a constant closed-loop delay, with compensation off, the paper's
predictor and the rollout predictor (ROS-free closed loop, paced5g_sim.closed_loop).

The fast circle (1 m at 0.5 m/s) is flown for --duration seconds per case with the default
solver; the delay is split evenly between the uplink (odometry, loop-back) and the downlink
(commands) and estimated by the state estimator's own delay estimator from the loop-back.
Plants: "model" (the MPC's model, eqs. 1-4) and, when paced5g_sim is importable, "sim" (its
rigid body, rotors, firmware attitude loop and noisy mocap). Prints, per plant, the RMS
tracking error after --settle seconds [cm] (with the predictors' own position estimation RMS
[cm] in brackets), marks unstable runs, and checks the targets on the rollout column.

    python src/paced5g_sim/bench/bench_delay_sweep.py [--plants model,sim] [--delays 0,33,67,...]
"""
import argparse
import os
import sys
import time

from paced5g_control.params import ModelParams, NmpcConfig
from paced5g_control.solver_guard import NmpcOptimizer
from paced5g_control.solvers import DEFAULT_SOLVER
from paced5g_sim.closed_loop import LoopConfig, run

PREDICTORS = ("none", "paper", "rollout")
STABLE_MAX_ERROR = 0.5   # [m] a run whose error ever exceeds this after settling counts as unstable


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--plants", default="model,sim")
    ap.add_argument("--delays", default="0,33,67,100,150,200,250", help="closed-loop delays [ms]")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--settle", type=float, default=4.0)
    ap.add_argument("--no-codegen", action="store_true")
    args = ap.parse_args(argv)
    delays = [float(d) / 1e3 for d in args.delays.split(",")]
    plants = [p for p in args.plants.split(",") if p]
    model = ModelParams()
    opt = NmpcOptimizer(NmpcConfig(), model, DEFAULT_SOLVER, {"codegen": not args.no_codegen})
    print("# bench_delay_sweep: %s, load average %s, %.0f s flights (RMS after %.0f s), fast circle, solver %s"
          % (os.uname().nodename, " ".join("%.2f" % a for a in os.getloadavg()), args.duration, args.settle,
             DEFAULT_SOLVER), flush=True)
    ok = True
    for plant in plants:
        rows = {}
        t0 = time.monotonic()
        for d in delays:
            for pred in PREDICTORS:
                cfg = LoopConfig(duration=args.duration, settle=args.settle, delay_up=d / 2, delay_down=d / 2,
                                 predictor=pred, plant=plant)
                rows[(d, pred)] = run(cfg, model, opt).metrics
        print("\n## plant: %s (%.0f s)\n" % (plant, time.monotonic() - t0))
        print("| delay ms | " + " | ".join("%s RMS cm (est. cm)" % p for p in PREDICTORS) + " |")
        print("|---|" + "---|" * len(PREDICTORS))
        for d in delays:
            cells = []
            for pred in PREDICTORS:
                m = rows[(d, pred)]
                stable = not m["diverged"] and m["max_error"] < STABLE_MAX_ERROR
                est = "" if pred == "none" or m["estimation_rms"] != m["estimation_rms"] else \
                    " (%.2f)" % (100 * m["estimation_rms"])
                cells.append("%.2f%s%s" % (100 * m["rms"], est, "" if stable else " UNSTABLE"))
            print("| %.0f | %s |" % (1e3 * d, " | ".join(cells)))
        base = rows.get((0.0, "rollout"))
        if base is not None and (0.067, "rollout") in rows:
            ratio = rows[(0.067, "rollout")]["rms"] / base["rms"]
            print("\ntarget (%s) rollout 67 ms < 1.5x the 0 ms error: %.2fx -> %s" % (plant, ratio,
                                                                                  "met" if ratio < 1.5 else "NOT met"))
            ok &= ratio < 1.5
        stable_to = [d for d in delays if not rows[(d, "rollout")]["diverged"]
                     and rows[(d, "rollout")]["max_error"] < STABLE_MAX_ERROR]
        first_bad = min([d for d in delays if d not in stable_to], default=None)
        reach = max([d for d in stable_to if first_bad is None or d < first_bad], default=0.0)
        print("target (%s) rollout stable to >= 200 ms: stable up to %.0f ms -> %s" % (
            plant, 1e3 * reach, "met" if reach >= 0.2 else "NOT met"))
        ok &= reach >= 0.2
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
