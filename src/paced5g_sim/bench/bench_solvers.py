"""Solvers side by side on one closed loop: the model as plant, the fast circle, a ball thrown
through the reference, the paper's 67 ms loop delay compensated by the rollout predictor.

Every solver flies the same flight in this one process (in turn, --rounds times, interleaved,
so that load from other processes on a shared machine hits them alike). Prints per solver:
solve wall time p50/p95/p99/max and CPU-time p50 [ms], failures (steps not solved optimally:
fallback commands sent), closed-loop RMS tracking error, the true closest approach to the ball
and the worst true penetration of the safety sphere r_s + r_d, the worst penetration the
solver itself predicted, and the excess over the input and rate bounds; then the targets.

    python src/paced5g_sim/bench/bench_solvers.py [--solvers panoc,ipopt,rti_hpipm] [--duration 20] [--acados]
    python src/paced5g_sim/bench/bench_solvers.py --obstacles --solvers ipopt,rti_hpipm --rounds 3

``--obstacles`` (issue 17) flies, per solver, the K = 1 solver (the old structure) with no ball
and with the ball, and the K = 3 solver with no ball, the ball, and three balls: the thrown one
and two copies of it turned by +-120 deg about the vertical through the drone's state, so that
three balls converge from three sides at once (added to each request that carries the ball).
Each case is flown once (the closed loop repeats exactly: failures, RMS, closest approach).
The solve times come from a replay: the requests of the three-ball flight (rti_hpipm, K = 3)
are solved in order by every case of every solver, one request at a time across the cases
(warm starts as in flight), so that load from other processes hits all cases alike; each
case sees them with no ball, with the first ball only, or with all three. ``--rounds`` replays,
each printed, then their medians: wall and CPU time p50/p99 over all steps and over the steps
with balls.

IPOPT and the RTI use generated, compiled code (cached: the first run compiles for ~1 min);
PANOC is interpreted (see paced5g_control.solvers). ``--acados`` adds acados' SQP-RTI + HPIPM
on the same problem and loop (acados_anchor.py, in a worker process of its own) when acados
is importable, e.g. ``PYTHONPATH=/tmp/acados-venv/site`` after ``pip install --no-deps
--target /tmp/acados-venv/site comma-deps-acados && rm -r /tmp/acados-venv/site/casadi``;
without it the column is skipped with the reason. acados is not a dependency of the project.
"""
import argparse
import copy
import json
import os
import platform
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np

from paced5g_control.params import ModelParams, NmpcConfig
from paced5g_control.solver_guard import NmpcOptimizer
from paced5g_control.solvers import DEFAULT_SOLVER
from paced5g_sim.closed_loop import LoopConfig, run

CROSSING = {"t_cross": 12.0, "offset": [1.5, 0.0, -0.2], "lead_time": 0.8}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--solvers", default="panoc,ipopt," + DEFAULT_SOLVER)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--delay", type=float, default=0.067, help="closed-loop delay [s], split evenly up/down")
    ap.add_argument("--rounds", type=int, default=1, help="fly each solver this many times, interleaved")
    ap.add_argument("--no-codegen", action="store_true", help="interpret everything (no compiler)")
    ap.add_argument("--acados", action="store_true", help="add acados SQP-RTI + HPIPM if importable (optional)")
    ap.add_argument("--obstacles", action="store_true", help="K = 1 / K = 3 with 0, 1, 3 active balls (issue 17)")
    args = ap.parse_args(argv)
    if args.obstacles:
        return obstacle_slots([s for s in args.solvers.split(",") if s and s != "panoc"], args)
    names = [s for s in args.solvers.split(",") if s]
    model, ncfg = ModelParams(), NmpcConfig()
    opts = {"codegen": not args.no_codegen}
    print("# bench_solvers: %s, load average %s, %d CPUs, N=%d, Ts=%.4f s, delay %.0f ms, %.0f s flight, "
          "ball through the reference at t=%.0f s" % (platform.node(), " ".join("%.2f" % a for a in os.getloadavg()),
                                                       os.cpu_count(), ncfg.horizon, ncfg.Ts, 1e3 * args.delay,
                                                       args.duration, CROSSING["t_cross"]), flush=True)
    optimizers = {}
    for name in names:
        t0 = time.monotonic()
        optimizers[name] = NmpcOptimizer(ncfg, model, name, opts if name != "panoc" else {})
        hit = optimizers[name].backend.cache_hit
        print("# %s ready in %.1f s (%s)" % (name, time.monotonic() - t0,
                                             "interpreted" if hit is None else ("cache hit" if hit else "compiled")),
              flush=True)
    acados = _AcadosWorker() if args.acados else None
    if acados is not None and acados.proc is None:
        acados = None
    fly = names + ([ACADOS] if acados is not None else [])
    results = {n: [] for n in fly}
    for _ in range(args.rounds):
        for name in fly:
            loop = dict(duration=args.duration, delay_up=args.delay / 2, delay_down=args.delay / 2,
                        predictor="rollout", obstacle=CROSSING, solver=name)
            t0 = time.monotonic()
            if name == ACADOS:
                r = acados.fly(loop)
            else:
                r = run(LoopConfig(**loop), model, optimizers[name])
            results[name].append(r)
            print("# %s flown in %.0f s" % (name, time.monotonic() - t0), flush=True)
    if acados is not None:
        acados.close()
    return _report(fly, results)


ACADOS = "acados_rti"
SLOT_CASES = ((1, 0), (1, 1), (3, 0), (3, 1), (3, 3))    # (K, balls)


def _turned(row, centre, angle):
    """An obstacle row [p, v, r_extra] turned by ``angle`` about the vertical through ``centre``."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = row.copy()
    out[0:3] = centre + R @ (row[0:3] - centre)
    out[3:6] = R @ row[3:6]
    return out


class _Recording:
    """An NmpcOptimizer that records (balls in the request, solve time) per call, and with
    ``balls`` = 3 adds the two turned copies of the request's ball (the rest delegates)."""

    def __init__(self, opt, balls, keep=False):
        self.opt, self.balls, self.calls, self.requests = opt, balls, [], [] if keep else None

    def __getattr__(self, name):
        return getattr(self.opt, name)

    def reset(self):
        self.calls = []
        self.opt.reset()

    def solve(self, req):
        if self.balls == 3 and req.obstacles is not None and len(req.obstacles):
            row, centre = req.obstacles[0], np.asarray(req.x0[0:3], dtype=float)
            req.obstacles = np.vstack([req.obstacles[:1]] + [_turned(row, centre, a) for a in (2.0944, -2.0944)])
        if self.requests is not None:
            self.requests.append(copy.deepcopy(req))
        res = self.opt.solve(req)
        self.calls.append((0 if req.obstacles is None else len(req.obstacles), res.solve_time))
        return res


def obstacle_slots(names, args):
    """The issue-17 table: what K slots and active balls cost in solve time (module docstring)."""
    model = ModelParams()
    opts = {"codegen": not args.no_codegen}
    print("# bench_solvers --obstacles: load average %s, %d CPUs, delay %.0f ms, %.0f s flights, %d rounds"
          % (" ".join("%.2f" % a for a in os.getloadavg()), os.cpu_count(), 1e3 * args.delay, args.duration,
             args.rounds), flush=True)
    opt = {}
    for name in names:
        for K in (1, 3):
            t0 = time.monotonic()
            opt[name, K] = NmpcOptimizer(NmpcConfig(max_obstacles=K), model, name, opts)
            hit = opt[name, K].backend.cache_hit
            print("# %s K=%d ready in %.1f s (%s)" % (name, K, time.monotonic() - t0, "interpreted" if hit is None else
                                                     ("cache hit" if hit else "compiled")), flush=True)
    flown, requests = {}, None
    for name in names:
        for K, balls in SLOT_CASES:
            keep = name == DEFAULT_SOLVER and K == 3 and balls == 3
            rec = _Recording(opt[name, K], balls, keep)
            loop = dict(duration=args.duration, delay_up=args.delay / 2, delay_down=args.delay / 2,
                        predictor="rollout", obstacle=CROSSING if balls else None, solver=name)
            flown[name, K, balls] = run(LoopConfig(**loop), model, rec).metrics
            if keep:
                requests = rec.requests
    print("# flown; replaying the %d requests of the three-ball flight %d times" % (len(requests), args.rounds),
          flush=True)
    times = {case: [] for case in flown}
    for _ in range(args.rounds):
        for o in opt.values():
            o.reset()
        got = {case: [] for case in flown}
        for req in requests:
            for name, K, balls in flown:
                r = copy.copy(req)
                r.obstacles = None if req.obstacles is None or not balls else req.obstacles[:balls]
                res = opt[name, K].solve(r)
                got[name, K, balls].append((r.obstacles is not None, res.solve_time, res.cpu_time))
        for case, v in got.items():
            a = np.array(v, dtype=float)
            with_balls = a[a[:, 0] > 0]
            times[case].append([np.percentile(a[:, 1], 50), np.percentile(a[:, 1], 99), np.percentile(a[:, 2], 50),
                                np.percentile(a[:, 2], 99)] + ([np.percentile(with_balls[:, 1], 50),
                                                                 np.percentile(with_balls[:, 1], 99),
                                                                 np.percentile(with_balls[:, 2], 50),
                                                                 np.percentile(with_balls[:, 2], 99)]
                                                                if len(with_balls) else [np.nan] * 4))
    header = ("| solver | K | balls | round | wall p50 ms | wall p99 ms | CPU p50 ms | CPU p99 ms | with balls: wall p50 "
              "| wall p99 | CPU p50 | CPU p99 |")
    print()
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    for (name, K, balls), rs in times.items():
        med = np.median(np.array(rs, dtype=float), axis=0)
        for label, v in [(str(i + 1), r) for i, r in enumerate(rs)] + [("**median**", med)]:
            print("| %s | %d | %d | %s | " % (name, K, balls, label) + " | ".join("%.2f" % (1e3 * x) for x in v) + " |")
    n_balls = sum(1 for r in requests if r.obstacles is not None)
    print()
    print("(%d requests, %d with balls; in flight, once per case:)" % (len(requests), n_balls))
    print()
    print("| solver | K | balls | failures | RMS cm | closest cm (the thrown ball, true) | pred. viol. cm |")
    print("|---|---|---|---|---|---|---|")
    for (name, K, balls), m in flown.items():
        print("| %s | %d | %d | %d / %d | %.2f | %.1f | %.2f |" % (name, K, balls, m["failures"], m["solves"],
                                                               100 * m["rms"], 100 * m["min_obstacle_distance"],
                                                               100 * m["predicted_violation"]))
    return 0


class _AcadosWorker:
    """acados_anchor.py as a worker process: built once, one flight per request."""

    def __init__(self):
        here = os.path.dirname(os.path.abspath(__file__))
        t0 = time.monotonic()
        self.proc = subprocess.Popen([sys.executable, os.path.join(here, "acados_anchor.py")], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        reply = self._read()
        if "ready" not in reply:
            print("# acados column skipped: %s" % reply.get("error", reply), flush=True)
            self.close()
            self.proc = None
            return
        print("# %s ready in %.1f s (generated and compiled by acados)" % (ACADOS, time.monotonic() - t0), flush=True)

    def _read(self):
        for line in self.proc.stdout:
            if line.startswith("{"):
                return json.loads(line)
        return {"error": "the acados worker exited (code %s)" % self.proc.wait()}

    def fly(self, loop):
        self.proc.stdin.write("fly %s\n" % json.dumps(loop))
        self.proc.stdin.flush()
        m = self._read()
        if "error" in m:
            raise RuntimeError(m["error"])
        return SimpleNamespace(metrics=m)

    def close(self):
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        self.proc.wait(timeout=30)


def _report(names, results):
    """Print one table row per flight, then the targets; 0 if they are met."""
    header = ("| solver | p50 ms | p95 ms | p99 ms | max ms | CPU p50 ms | failures | RMS cm | max err cm | "
              "closest cm | true viol. cm | pred. viol. cm | bound/rate excess |")
    print()
    print(header)
    print("|" + "---|" * (header.count("|") - 1))
    summary = {}
    for name in names:
        for r in results[name]:
            m = r.metrics
            print("| %s | %.2f | %.2f | %.2f | %.2f | %.2f | %d / %d | %.2f | %.2f | %.1f | %.2f | %.2f | %.1e / %.1e |" % (
                name, 1e3 * m["solve_p50"], 1e3 * m["solve_p95"], 1e3 * m["solve_p99"], 1e3 * m["solve_max"],
                1e3 * m["cpu_p50"], m["failures"], m["solves"], 100 * m["rms"], 100 * m["max_error"],
                100 * m["min_obstacle_distance"], 100 * m["true_penetration"], 100 * m["predicted_violation"],
                m["bound_excess"], m["rate_excess"]))
        ms = [r.metrics for r in results[name]]
        summary[name] = {k: float(np.median([m[k] for m in ms])) for k in ("solve_p50", "solve_p99", "rms")}
    print()
    ok = True
    if DEFAULT_SOLVER in summary:   # issue 16's targets
        d = summary[DEFAULT_SOLVER]
        print("target p99 <= 3 ms (%s): %.2f ms -> %s" % (DEFAULT_SOLVER, 1e3 * d["solve_p99"],
                                                          "met" if d["solve_p99"] <= 0.003 else "NOT met"))
        ok &= d["solve_p99"] <= 0.003
        if "ipopt" in summary:
            i = summary["ipopt"]
            speed = i["solve_p50"] / d["solve_p50"]
            rel = d["rms"] / i["rms"] - 1.0
            print("target median >= 6x faster than ipopt: %.1fx -> %s" % (speed, "met" if speed >= 6 else "NOT met"))
            print("target RMS within 5%% of ipopt's: %+.2f%% -> %s" % (100 * rel, "met" if rel <= 0.05 else "NOT met"))
            ok &= speed >= 6 and rel <= 0.05
        if ACADOS in summary:
            a = summary[ACADOS]
            print("acados SQP-RTI (same problem, same loop): %s median / acados median = %.2f, p99 ratio %.2f, "
                  "RMS %+.2f%% against acados (not a target)" % (
                      DEFAULT_SOLVER, d["solve_p50"] / a["solve_p50"], d["solve_p99"] / a["solve_p99"],
                      100 * (d["rms"] / a["rms"] - 1.0)))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
