"""How well the state estimator knows a thrown ball, sample by sample, and what activation costs.

ROS-free: random throws (3-8 m/s from 2-3 m, as at a drone near 0.8 m; until the ball's centre
reaches the floor) are measured by the simulator's mocap bridge (paced5g_sim.mocap.MarkerTrack:
0.3 mm noise at 100 Hz, the velocity differenced from positions and low-passed, 0 on the first
sample), fed to ``StateEstimatorCore`` one sample at a time, and predicted ``tau`` ahead (the
delay estimate, tau_hat = tau: the prediction made at the sample's arrival). Each prediction is
compared with the true ball at measurement_stamp + tau.

Rows: ``today`` is HEAD's obstacle before issue #17 (exact free fall from the odometry's
position and twist, every sample active); ``ballistic`` / ``euler`` the same models with the
tracker's activation and ends; ``kalman`` the ballistic filter (the default). Columns: the error
at the track's 1st, 2nd, 3rd sample and from the 3rd on (p50 / p95 / max), the share of
predictions published active, the largest error of an active one, and for the alternative to
waiting ("active at once, the radius inflated by k sigma") the inflation 3 sigma needs at the
1st and 2nd sample.

    python src/paced5g_sim/bench/bench_obstacle_tracker.py [--throws 300] [--seed 1] [--tau 0.067,0.15]
"""
import argparse
import math
import random
import time

import numpy as np

G = 9.81


def throws(n, seed):
    rng = random.Random(seed)
    for _ in range(n):
        yield ([rng.uniform(-3, -2), rng.uniform(-1, 1), rng.uniform(0.5, 1.5)],
               [rng.uniform(3, 8), rng.uniform(-1, 1), rng.uniform(1, 4)])


def truth(p0, v0, t):
    return [p0[0] + v0[0] * t, p0[1] + v0[1] * t, p0[2] + v0[2] * t - 0.5 * G * t * t]


def run(model, tau, n, seed):
    """Errors of one variant: {sample index: [errors]}, [(error, active)], [sigma at 1st, 2nd]."""
    from paced5g_control.estimation_core import StateEstimatorCore
    from paced5g_control.odometry import OdometrySample
    from paced5g_control.params import ModelParams
    from paced5g_control.predictor import predict_obstacle_ballistic
    from paced5g_sim.mocap import MarkerTrack, MocapParams

    by_k, published, sigmas = {}, [], {1: [], 2: []}
    mocap = MocapParams()
    rng = random.Random(seed + 1)
    for p0, v0 in throws(n, seed):
        core = StateEstimatorCore(ModelParams(), {"delay": {"prior": tau}, "obstacle_model":
                                                  "ballistic" if model == "today" else model})
        bridge = MarkerTrack(mocap, rng)
        for k in range(300):
            t = k * 0.01
            p_true = truth(p0, v0, t)
            if p_true[2] < 0.0:
                break                                        # the sim's ball: gone below the floor
            z, _, v = bridge.sample(p_true)
            sample = OdometrySample(t, np.array(z), np.array(v), 0.0, 0.0, 0.0, True)
            core.on_obstacle_odometry(sample, t, obstacle_id=0)
            if model == "today":
                p, _ = predict_obstacle_ballistic(z, v, tau)
                err = math.dist(p, truth(p0, v0, t + tau))
                by_k.setdefault(k + 1, []).append(err)
                published.append((err, True))
                continue
            for o in core.predict_obstacles(t):
                if o.track == "ended":
                    continue
                err = math.dist(o.state.x[:3], truth(p0, v0, o.state.measurement_stamp + o.state.tau))
                by_k.setdefault(o.samples, []).append(err)
                published.append((err, o.state.active))
                if o.samples in sigmas:
                    sigmas[o.samples].append(o.position_sigma)
    return by_k, published, sigmas


def _pct(xs, q):
    return float(np.percentile(xs, q)) if xs else float("nan")


def _cell(xs):
    return "%.2f / %.2f / %.2f" % (100 * _pct(xs, 50), 100 * _pct(xs, 95), 100 * max(xs)) if xs else "-"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--throws", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tau", default="0.067,0.15", help="horizons [s], comma-separated")
    a = ap.parse_args(argv)
    print("| tau ms | obstacle | 1st cm (p50 / p95 / max) | 2nd cm | 3rd cm | from 3rd on cm | active | max active cm "
          "| 3 sigma at 1st / 2nd cm | s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for tau in (float(x) for x in a.tau.split(",")):
        for model in ("today", "euler", "ballistic", "kalman"):
            t0 = time.perf_counter()
            by_k, pub, sig = run(model, tau, a.throws, a.seed)
            late = [e for k, es in by_k.items() if k >= 3 for e in es]
            act = [e for e, on in pub if on]
            inflate = " / ".join("%.1f" % (300 * _pct(sig[k], 50)) if sig[k] else "-" for k in (1, 2))
            print("| %.0f | %s | %s | %s | %s | %s | %.1f %% | %.2f | %s | %.1f |"
                  % (1e3 * tau, model, _cell(by_k.get(1, [])), _cell(by_k.get(2, [])), _cell(by_k.get(3, [])),
                     _cell(late), 100.0 * len(act) / max(1, len(pub)), 100 * max(act) if act else 0.0,
                     inflate if model != "today" else "-", time.perf_counter() - t0))


if __name__ == "__main__":
    main()
