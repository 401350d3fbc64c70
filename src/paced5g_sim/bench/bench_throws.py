"""Scenario 2 at scale (issue 17): hundreds of random throws at the drone, avoidance measured.

The ROS-free closed loop (paced5g_sim.closed_loop: the edge's estimator with its obstacle
tracker, the K-obstacle NMPC, the optimizer) flies the fast circle (1 m at 0.5 m/s) on the
simulator plant at its realistic mismatch (heavier airframe, slower rotors and attitude loop,
battery sag); the balls fly in the simulator and its mocap measures them (0.3 mm noise, 100 Hz).
Throws come from paced5g_sim.throws.ThrowSampler (random speed through the flight time, aim
point, launch point and timing; 20 % pairs), ``--per-flight`` of them a flight, ``--spacing``
seconds apart after ``--settle`` seconds; the same throws are flown at every closed-loop delay
(``--delays``, split evenly up and down). Per throw:

- closest approach: the true centre-to-centre distance of the drone to the nearest of its balls
  (2 ms truth); "kept at >= r_d" / ">= r_s + r_d" are shares of the avoidable throws;
- avoidable: paced5g_sim.throws.assess (the reachability bound stated in that module) for each
  ball; a throw is unavoidable when one of its balls is; unavoidable throws are listed apart;
- recovery: from the throw's last closest approach until the tracking error is below 10 cm and
  stays there for the rest of the interval to the next launch (at least 0.5 s), "not
  recovered" otherwise;
- prediction error: every obstacle prediction the estimator made after an odometry (what the
  mpc received), against the ball's true position at the instant it is for (resting on the floor
  after landing, so a prediction flying on is an error); "from the 3rd sample" counts the
  predictions of tracks with >= 3 samples that are not ended, for instants while the ball still
  flies (active or not: the filter's accuracy), "active" every prediction given to the NMPC as
  active, whenever it is for (landed balls included: the floor hole of issue 17).

Targets (``--check`` exits 1 on a miss): >= 99 % of avoidable throws kept at >= r_d at 67 ms and
>= 97 % at 150 ms; prediction error p95 <= 1 cm from the 3rd sample; no active prediction off by
more than 5 cm. A benchmark, not a test.

    python src/paced5g_sim/bench/bench_throws.py [--throws 300] [--seed 1] [--jobs 2] [--check] [--json F]
"""
import argparse
import json
import math
import multiprocessing
import os
import sys
import time

import numpy as np

_OPT = {}
TARGET_KEPT = {0.067: 0.99, 0.15: 0.97}
TARGET_P95, TARGET_ACTIVE_MAX = 0.01, 0.05


def _optimizer():
    """One optimizer per worker process (the compiled solver is loaded from the cache once)."""
    if "opt" not in _OPT:
        from paced5g_control.params import ModelParams, NmpcConfig
        from paced5g_control.solver_guard import NmpcOptimizer
        from paced5g_control.solvers import DEFAULT_SOLVER

        _OPT["opt"] = NmpcOptimizer(NmpcConfig(), ModelParams(), DEFAULT_SOLVER, {"codegen": True})
    return _OPT["opt"]


def path_of(trajectory):
    """The reference the closed loop flies, as position(t)."""
    from paced5g_control.params import TrajectoryConfig
    from paced5g_control.trajectory import make_shape

    shape = make_shape(TrajectoryConfig.from_dict(trajectory))
    return lambda t: shape(t)[0]


def flight_events(args, k):
    """The throw events of flight ``k`` (the same at every delay)."""
    from paced5g_sim import throws as T

    n = min(args.per_flight, args.throws - k * args.per_flight)
    sampler = T.ThrowSampler(flight_time=tuple(args.flight_time))
    return T.schedule(args.seed * 100003 + k, n, args.settle, args.spacing, path_of(args.trajectory), sampler)


def fly(job):
    """One flight: (delay, flight index, per-throw rows, prediction errors, counters)."""
    from paced5g_control.params import ModelParams, NmpcConfig
    from paced5g_sim.closed_loop import LoopConfig, run

    args, k, delay = job
    events = flight_events(args, k)
    duration = args.settle + len(events) * args.spacing + 1.0
    cfg = LoopConfig(duration=duration, settle=args.settle, delay_up=delay / 2, delay_down=delay / 2, plant="sim",
                     mismatch=args.mismatch, trajectory=dict(args.trajectory),
                     throws=[th for ev in events for th in ev.throws],
                     estimator={"obstacles": dict(args.obstacles)} if args.obstacles else {})
    t0 = time.monotonic()
    r = run(cfg, ModelParams(), _optimizer())
    wall = time.monotonic() - t0
    rows, pred = judge(events, r, delay, NmpcConfig(), path_of(args.trajectory), duration)
    return delay, k, rows, pred, {"wall": wall, "sim_time": duration, "diverged": r.metrics["diverged"],
                                  "failures": r.metrics["failures"]}


def _key_value(text):
    """'key=value' -> (key, value as YAML reads it)."""
    import yaml

    key, sep, value = text.partition("=")
    if not sep or not key:
        raise SystemExit("--obstacles wants KEY=VALUE, got %r" % text)
    return key, yaml.safe_load(value)


def judge(events, r, delay, ncfg, path, t_end):
    """Per-throw rows and the prediction errors of one flight (see the module docstring)."""
    from paced5g_sim import throws as T

    a_lat = T.lateral_acceleration(ncfg.angle_max)
    launches = {}                    # ball -> its throws in launch order (LoopResult.closest's numbering)
    for ev in events:
        for th in ev.throws:
            launches.setdefault(th.ball, []).append(th)
    err = np.linalg.norm(r.position - r.reference, axis=1)
    rows = []
    for j, ev in enumerate(events):
        reach = [T.assess(th, path, ncfg.r_d, a_lat, delay) for th in ev.throws]
        close = [r.closest.get((th.ball, launches[th.ball].index(th) + 1), (math.inf, math.nan))
                 for th in ev.throws]
        t_next = events[j + 1].t if j + 1 < len(events) else t_end
        t_cpa = max(c[1] for c in close)
        rec = T.recovery_time(r.t, err, t_cpa, t_next, tol=0.10, hold=0.5) if math.isfinite(t_cpa) else None
        rows.append({"kind": ev.kind, "t": ev.t, "closest": min(c[0] for c in close),
                     "per_ball": [c[0] for c in close], "avoidable": all(x.avoidable for x in reach),
                     "d_miss": min(x.d_miss for x in reach), "margin": min(x.d_miss + x.escape for x in reach),
                     "time_to_cpa": min(x.t_cpa - th.t for x, th in zip(reach, ev.throws)),
                     "speed": max(ev.speeds()), "recovery": rec})
    return rows, prediction_errors(r.obstacle_predictions, launches)


def prediction_errors(P, launches):
    """Per prediction: (error [m], active, samples, ended, seconds since launch of its target, whether the
    ball is still in flight at the instant it is for)."""
    from paced5g_sim.throws import ball_path

    out = []
    for row in P:
        _made, ball, t_target, x, y, z, active, samples, _sig, ended = row
        ths = [th for th in launches.get(int(ball), []) if th.t <= t_target + 1e-9]
        if not ths:
            continue
        th = ths[-1]
        truth, flying = ball_path(th, [t_target])
        out.append((float(np.linalg.norm(truth[0] - (x, y, z))), bool(active), int(samples), bool(ended),
                    float(t_target - th.t), bool(flying[0])))
    return out


def stats(rows, preds, ncfg):
    from paced5g_sim import throws as T

    s = T.summary(rows, ncfg.r_s, ncfg.r_d)
    e = np.array([p[0] for p in preds]) if preds else np.zeros(0)
    act = np.array([p[1] for p in preds], dtype=bool) if preds else np.zeros(0, bool)
    n3 = np.array([p[2] >= 3 and not p[3] and p[5] for p in preds], dtype=bool) if preds else np.zeros(0, bool)
    first = np.array([p[2] < 3 and not p[3] and p[5] for p in preds], dtype=bool) if preds else np.zeros(0, bool)
    s["pred_from_3rd"] = T.percentiles(e[n3], (50, 95))
    s["pred_first_two"] = T.percentiles(e[first], (50, 95))
    s["pred_active"] = T.percentiles(e[act], (50, 95))
    s["speed"] = T.percentiles([r["speed"] for r in rows], (50,))
    s["time_to_cpa"] = T.percentiles([r["time_to_cpa"] for r in rows], (50,))
    return s


def cm(x):
    return "-" if x is None or not math.isfinite(x) else "%.1f" % (100 * x)


def print_table(res, delays, ncfg):
    cols = [res[d]["stats"] for d in delays]
    hdr = "| metric | " + " | ".join("%.0f ms" % (1e3 * d) for d in delays) + " |"
    print(hdr)
    print("|---|" + "---|" * len(delays))

    def row(name, f):
        print("| %s | %s |" % (name, " | ".join(f(s) for s in cols)))

    row("throws (pairs)", lambda s: "%d (%d)" % (s["throws"], s["pairs"]))
    row("unavoidable by the bound", lambda s: "%d" % s["unavoidable"])
    row("avoidable kept >= r_d (%.0f cm)" % (100 * ncfg.r_d), lambda s: "%.1f %%" % (100 * s["avoidable_kept_r_d"]))
    row("avoidable kept >= r_s + r_d (%.0f cm)" % (100 * (ncfg.r_s + ncfg.r_d)),
        lambda s: "%.1f %%" % (100 * s["avoidable_kept_r_s_r_d"]))
    row("avoidable closest: min / p1 / p5 / median [cm]", lambda s: " / ".join(
        cm(s["avoidable_closest"][q]) for q in ("min", "p1", "p5", "p50")))
    row("unavoidable: kept >= r_d, closest min / median [cm]", lambda s: "%s, %s / %s" % (
        "-" if not s["unavoidable"] else "%.0f %%" % (100 * s["unavoidable_kept_r_d"]),
        cm(s["unavoidable_closest"]["min"]), cm(s["unavoidable_closest"]["p50"])))
    row("all throws kept >= r_d", lambda s: "%.1f %%" % (100 * s["all_kept_r_d"]))
    row("recovery p50 / p95 / max [s] (not recovered)", lambda s: "%.2f / %.2f / %.2f (%d)" % (
        s["recovery"]["p50"], s["recovery"]["p95"], s["recovery"]["max"], s["not_recovered"]))
    row("prediction error from the 3rd sample p50 / p95 / max [cm] (n)", lambda s: "%s / %s / %s (%d)" % (
        cm(s["pred_from_3rd"]["p50"]), cm(s["pred_from_3rd"]["p95"]), cm(s["pred_from_3rd"]["max"]),
        s["pred_from_3rd"]["n"]))
    row("prediction error, samples 1-2: p50 / max [cm] (n)", lambda s: "%s / %s (%d)" % (
        cm(s["pred_first_two"]["p50"]), cm(s["pred_first_two"]["max"]), s["pred_first_two"]["n"]))
    row("active predictions: max error [cm] (n)", lambda s: "%s (%d)" % (
        cm(s["pred_active"]["max"]), s["pred_active"]["n"]))
    row("ball speed median / max [m/s]", lambda s: "%.1f / %.1f" % (s["speed"]["p50"], s["speed"]["max"]))
    row("launch to closest approach min / median [s]", lambda s: "%.2f / %.2f" % (
        s["time_to_cpa"]["min"], s["time_to_cpa"]["p50"]))
    row("flights diverged / fallback steps", lambda s: "%d / %d" % (s["diverged"], s["failures"]))


def targets(res, delays):
    out = []
    for d in delays:
        s = res[d]["stats"]
        want = TARGET_KEPT.get(round(d, 3))
        if want is not None:
            v = s["avoidable_kept_r_d"]
            out.append(("%.0f ms: >= %.0f %% of avoidable throws kept at >= r_d" % (1e3 * d, 100 * want),
                        "%.1f %% (%d of %d)" % (100 * v, round(v * s["avoidable"]), s["avoidable"]), v >= want))
        p95, mx = s["pred_from_3rd"]["p95"], s["pred_active"]["max"]
        out.append(("%.0f ms: prediction error p95 <= 1 cm from the 3rd sample" % (1e3 * d), "%s cm" % cm(p95),
                    math.isfinite(p95) and p95 <= TARGET_P95))
        out.append(("%.0f ms: no active prediction off by > 5 cm" % (1e3 * d), "max %s cm" % cm(mx),
                    not (mx > TARGET_ACTIVE_MAX)))
    return out


def progress(o, i, n, t0):
    """One line on stderr per finished flight (a long run shows it is alive)."""
    d, k, rows, _p, info = o
    sys.stderr.write("flight %d/%d (%.0f ms #%d): %d throws, closest %.1f cm, %.0f s wall, %.0f s in\n" % (
        i + 1, n, 1e3 * d, k, len(rows), 100 * min([r["closest"] for r in rows] or [math.nan]), info["wall"],
        time.monotonic() - t0))
    return o


def main(argv=None):
    from paced5g_sim.throws import ThrowSampler

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--throws", type=int, default=300, help="throw events per delay (pairs count once)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--delays", default="67,150", help="closed-loop delays [ms]")
    ap.add_argument("--per-flight", type=int, default=10, help="throws per flight")
    ap.add_argument("--spacing", type=float, default=4.0, help="seconds between launches")
    ap.add_argument("--settle", type=float, default=4.0, help="seconds of flight before the first throw")
    ap.add_argument("--mismatch", default="realistic")
    ap.add_argument("--flight-time", type=float, nargs=2, default=ThrowSampler.flight_time, metavar=("LO", "HI"),
                    help="launch to aim point [s], uniform (sets the speeds; default %g %g)" % ThrowSampler.flight_time)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (one per core)")
    ap.add_argument("--obstacles", action="append", default=[], metavar="KEY=VALUE",
                    help="override a state_estimator/obstacles setting (a variant to compare side by side), "
                         "e.g. --obstacles activation_sigma=0.02")
    ap.add_argument("--json", help="write every row and statistic here")
    ap.add_argument("--check", action="store_true", help="exit 1 when a target is missed")
    args = ap.parse_args(argv)
    args.flight_time = tuple(args.flight_time)
    args.obstacles = [_key_value(kv) for kv in args.obstacles]
    args.trajectory = {"shape": "fast_circle"}
    delays = [float(v) / 1e3 for v in args.delays.split(",")]
    flights = int(math.ceil(args.throws / float(args.per_flight)))
    todo = [(args, k, d) for d in delays for k in range(flights)]
    from paced5g_control.params import NmpcConfig

    ncfg = NmpcConfig()
    if args.obstacles:
        print("# state_estimator/obstacles overridden: %s" % ", ".join("%s=%r" % kv for kv in args.obstacles))
    print("# bench_throws: %s, load average %s, %d throws x %d delays in %d flights of <= %d throws, seed %d, "
          "%s plant, flight times %g-%g s, %d jobs" % (
              os.uname().nodename, " ".join("%.2f" % a for a in os.getloadavg()), args.throws, len(delays), len(todo),
              args.per_flight, args.seed, args.mismatch, args.flight_time[0], args.flight_time[1], args.jobs),
          flush=True)
    t0 = time.monotonic()
    if args.jobs > 1:
        with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
            out = [progress(o, i, len(todo), t0) for i, o in enumerate(pool.imap_unordered(fly, todo))]
    else:
        out = [progress(fly(j), i, len(todo), t0) for i, j in enumerate(todo)]
    res = {d: {"rows": [], "preds": [], "diverged": 0, "failures": 0, "wall": 0.0} for d in delays}
    for d, _k, rows, preds, info in sorted(out, key=lambda o: (o[0], o[1])):
        res[d]["rows"] += rows
        res[d]["preds"] += preds
        res[d]["diverged"] += int(info["diverged"])
        res[d]["failures"] += int(info["failures"])
        res[d]["wall"] += info["wall"]
    for d in delays:
        res[d]["stats"] = stats(res[d]["rows"], res[d]["preds"], ncfg)
        res[d]["stats"].update(diverged=res[d]["diverged"], failures=res[d]["failures"])
    print("# %.0f s wall (%.0f s of flights in the workers), load average %s\n" % (
        time.monotonic() - t0, sum(res[d]["wall"] for d in delays), " ".join("%.2f" % a for a in os.getloadavg())))
    print_table(res, delays, ncfg)
    print("\nreachability bound: a throw is unavoidable when d_miss + a_lat T^2 / 2 < r_d for one of its balls, "
          "a_lat = g tan(%.1f deg) = %.2f m/s^2, T = closest approach to the path - (3rd mocap sample + delay); "
          "paced5g_sim.throws" % (math.degrees(ncfg.angle_max), 9.81 * math.tan(ncfg.angle_max)))
    for d in delays:
        bad = [r for r in res[d]["rows"] if r["avoidable"] and r["closest"] < ncfg.r_d]
        for r in bad:
            print("  %.0f ms miss: %s at t=%.2f, closest %.1f cm, d_miss %.1f cm, bound %.1f cm, to cpa %.2f s, "
                  "%.1f m/s" % (1e3 * d, r["kind"], r["t"], 100 * r["closest"], 100 * r["d_miss"],
                                100 * r["margin"], r["time_to_cpa"], r["speed"]))
    print("\n| target | measured | met |\n|---|---|---|")
    ok = True
    for name, value, met in targets(res, delays):
        print("| %s | %s | %s |" % (name, value, "yes" if met else "**no**"))
        ok &= met
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"%.0f" % (1e3 * d): {"stats": res[d]["stats"], "rows": res[d]["rows"]} for d in delays}, f,
                      indent=1, default=float)
    return 0 if ok or not args.check else 1


if __name__ == "__main__":
    sys.exit(main())
