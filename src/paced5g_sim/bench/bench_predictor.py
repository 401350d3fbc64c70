"""Benchmark: estimation error of the state predictors against a truth plant, and their cost.

Scenario: the fast circle (1 m radius at 0.5 m/s, z = 0.8 m) flown for ``--duration`` seconds.
Commands are produced at 30 Hz by a PD + feed-forward tracker that reads the true state at the
instant each command lands (an ideal compensator, so every delay flies the same kind of
trajectory; a little velocity noise on its input makes the command sequence jitter like a real
controller's). Each command is stamped on the edge ``d_down`` before it lands; its loop-back
and every odometry (100 Hz, noise-free truth so the table isolates the prediction error) reach
the edge ``d_up`` after. The estimator core (delay estimator, command history, predictor) is
replayed on these edge events exactly as the node runs it; each prediction is compared with
the truth at ``measurement_stamp + tau``.

Truth plants: "model" (the predictors' own model, eqs. 1-4: the rollout must be exact) and,
if paced5g_sim is importable, "sim" (paced5g_sim's rigid body with rotor lag and its firmware
attitude loop: model mismatch as in flight). "none" is the error of using the stale odometry.

Usage: bench_predictor.py [--plant model|sim|both] [--duration 20] [--delays 33,67,100,150]
"""
import argparse
import math
import sys
import timeit

import numpy as np

from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.model import integrate
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import ModelParams, NmpcConfig, TrajectoryConfig
from paced5g_control.predictor import make_predictor
from paced5g_control.trajectory import make_shape

P = ModelParams()
TS = NmpcConfig().Ts   # command period [s] (the shipped one: the defaults equal config/nmpc.yaml)
ODOM_DT = 0.01         # odometry period [s]
WARMUP = 2.0           # predictions before this [s] are not scored
PREDICTORS = (("none", "none", {}), ("paper", "paper", {"paper_position_velocity": "old"}),
              ("paper (mean v)", "paper", {"paper_position_velocity": "mean"}), ("rollout", "rollout", {}))


class Tracker:
    """PD + feed-forward on the fast circle -> u = [F, phi_d, theta_d] (model conventions)."""

    def __init__(self, seed=1, kp=4.0, kd=3.0, vel_noise=0.01):
        self.shape = make_shape(TrajectoryConfig(shape="fast_circle"))   # the shipped fast circle
        self.kp, self.kd, self.vel_noise = kp, kd, vel_noise
        self.rng = np.random.default_rng(seed)

    def __call__(self, t, x):
        p_ref, v_ref, a_ref = self.shape(t)
        v = x[3:6] + self.rng.normal(0.0, self.vel_noise, 3)
        a = a_ref + self.kp * (p_ref - x[0:3]) + self.kd * (v_ref - v) + np.asarray(P.drag) * v
        thrust = P.mass * (a + np.array([0.0, 0.0, P.gravity]))
        F = float(np.linalg.norm(thrust))
        phi_d = math.asin(max(-1.0, min(1.0, -thrust[1] / F))) / P.k_phi
        theta_d = math.atan2(thrust[0], thrust[2]) / P.k_theta
        return np.array([F, phi_d, theta_d])

    def start(self):
        p, v, _ = self.shape(0.0)
        return np.concatenate([p, v, [0.0, 0.0]])


class ModelPlant:
    """Eqs. 1-4 integrated with RK4 (1 ms steps); records its state at every stop."""

    name = "model"

    def __init__(self, x0):
        self.x, self.u, self.t = np.array(x0, float), P.hover_input(), 0.0
        self.times, self.states, self.inputs = [0.0], [self.x.copy()], [self.u]

    def set_command(self, t, u):
        self.u = u
        self.inputs[-1] = u  # a command always lands at a recorded stop

    def advance_to(self, t):
        if t > self.t:
            self.x = integrate(self.x, self.u, P, t - self.t, 0.001)
            self.t = t
            self.times.append(t)
            self.states.append(self.x.copy())
            self.inputs.append(self.u)

    def state(self):
        return self.x

    def truth(self, t):
        """Exact (to RK4 at 1 ms): integrate from the last stop before t with the input held there."""
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return integrate(self.states[i], self.inputs[i], P, t - self.times[i], 0.001)


class SimPlant:
    """paced5g_sim's Crazyflie: rigid body, rotor lag, firmware attitude loop at 500 Hz.

    Commands go through the one cmd_vel conversion (paced5g_msgs.crazyflie_cmd) and the
    driver model, as on the onboard side; the state is recorded at every physics tick."""

    name = "sim"

    def __init__(self, x0):
        from paced5g_msgs import crazyflie_cmd
        from paced5g_sim import driver, firmware, physics

        self._driver, self._cmd, self._physics = driver, crazyflie_cmd, physics
        qp, fp = physics.QuadParams(), firmware.FirmwareParams()
        self.quad = physics.Quadrotor(qp, position=tuple(x0[:3]))
        self.quad.s[3:6] = [float(a) for a in x0[3:6]]
        self.quad.set_rotor_speeds([qp.hover_rotor_speed] * 4)
        self.fw = firmware.Firmware(fp, qp)
        self.dt, self.t = 1.0 / fp.rate, 0.0
        self.counts = driver.new_counts()
        self.fw.force_unlocked(0.0, self._setpoint(P.hover_input()))
        self.times, self.states = [0.0], [self.state()]

    def _setpoint(self, u):
        f = self._cmd.command_to_twist_fields(u[0], u[1], u[2])
        return self._driver.cmd_vel_to_setpoint(f["linear_x"], f["linear_y"], f["linear_z"], f["angular_z"],
                                                self.counts)

    def set_command(self, t, u):
        self.fw.receive(t, self._setpoint(u))

    def advance_to(self, t):
        while self.t + self.dt <= t + 1e-12:
            self.quad.step(self.fw.update(self.t, self.quad.s), self.dt)
            self.t += self.dt
            self.times.append(self.t)
            self.states.append(self.state())

    def state(self):
        roll, pitch, _yaw = self.quad.euler()
        return np.array(list(self.quad.position) + list(self.quad.velocity) + [roll, pitch])

    def truth(self, t):
        """Linear interpolation between the 2 ms physics ticks (error ~ a h^2 / 8, well below 1 um)."""
        if getattr(self, "_arr", None) is None or len(self._arr) != len(self.states):
            self._arr = np.asarray(self.states)
        return np.array([np.interp(t, self.times, self._arr[:, j]) for j in range(self._arr.shape[1])])


def fly(plant_cls, d_down, d_up, duration, jitter=0.0, seed=2):
    """Fly the circle. Returns (plant, edge events): events are (edge time, kind, payload)."""
    rng = np.random.default_rng(seed)
    tracker = Tracker()
    plant = plant_cls(tracker.start())
    n_cmd = int(duration / TS)
    # stamped every TS on the edge; landing d_down (+- jitter) later, in seq order as the
    # onboard tunnel applies them
    stamps = np.arange(n_cmd) * TS
    land = np.maximum.accumulate(stamps + d_down + rng.uniform(-jitter, jitter, n_cmd))
    odom_t = np.arange(0.0, duration - 0.6, ODOM_DT)
    onboard = sorted([(t, 0, k) for k, t in enumerate(land) if t < duration] + [(t, 1, i) for i, t in enumerate(odom_t)])
    events = []
    for t, kind, i in onboard:
        plant.advance_to(t)
        if kind == 0:
            u = tracker(t, plant.state())
            plant.set_command(t, u)
            events.append((stamps[i], "cmd", (i + 1, stamps[i], u)))
            events.append((t + d_up + rng.uniform(-jitter, jitter), "loopback", (i + 1, stamps[i], u)))
        else:  # stamped with the time of the state (the sim's last physics tick, up to 2 ms back)
            events.append((t + d_up + rng.uniform(-jitter, jitter), "odom", (plant.t, plant.state())))
    plant.advance_to(duration)
    events.sort(key=lambda e: e[0])
    return plant, events


def score(plant, events, predictor, extra):
    """Replay the edge events through the estimator core; errors of each scored prediction."""
    core = StateEstimatorCore(P, dict(extra, predictor=predictor))
    err = []
    for t, kind, pay in events:
        if kind == "cmd":
            core.on_command(pay[0], pay[1], pay[2], TS)
        elif kind == "loopback":
            core.on_loopback(pay[0], pay[1], pay[2], TS, t)
        else:
            t_m, x = pay
            if core.on_uav_odometry(OdometrySample(t_m, x[0:3], x[3:6], x[6], x[7], 0.0, True), t) and t_m > WARMUP:
                pred = core.predict_uav(t)
                tau = core.delay.tau_hat if predictor == "none" else pred.tau  # "none": staleness
                err.append(pred.x - plant.truth(t_m + tau))
    return np.array(err)


def table_errors(plants, delays, duration, jitter_ms):
    rows = []
    cases = [(d, 0.0) for d in delays] + ([(67, jitter_ms)] if jitter_ms > 0 else [])
    for plant_cls in plants:
        for d_ms, jit_ms in cases:
            d = d_ms / 1000.0
            plant, events = fly(plant_cls, d / 2, d / 2, duration, jitter=jit_ms / 2000.0)
            for label, name, extra in PREDICTORS:
                e = score(plant, events, name, extra)
                pos = np.linalg.norm(e[:, 0:3], axis=1)
                vel = np.linalg.norm(e[:, 3:6], axis=1)
                att = np.linalg.norm(e[:, 6:8], axis=1)
                rows.append((plant.name, "%d%s" % (d_ms, " +-%g" % jit_ms if jit_ms else ""), label,
                             1e3 * math.sqrt(np.mean(pos ** 2)), 1e3 * pos.max(), 1e3 * math.sqrt(np.mean(vel ** 2)),
                             1e3 * math.sqrt(np.mean(att ** 2)), len(e)))
    print("Estimation error at measurement_stamp + tau (fast circle 1 m at 0.5 m/s, %g s, %d predictions per row)"
          % (duration, rows[0][-1] if rows else 0))
    print("| plant | delay [ms] | predictor | pos RMS [mm] | pos max [mm] | vel RMS [mm/s] | att RMS [mrad] |")
    print("|---|---|---|---:|---:|---:|---:|")
    for r in rows:
        print("| %s | %s | %s | %.3f | %.3f | %.2f | %.2f |" % r[:7])


def table_timing(repeat=2000):
    x = np.array([0.2, 1.0, 0.8, 0.5, -0.1, 0.05, 0.05, -0.1])
    u = P.hover_input() + np.array([0.01, 0.05, -0.05])
    print("\nPer-call time of predict() (median of 5 runs of %d calls)" % repeat)
    print("| predictor | tau [ms] | inputs | time [us] |")
    print("|---|---:|---:|---:|")
    for name in ("none", "paper", "rollout"):
        pred = make_predictor(name, P)
        for tau, n_in in ((0.067, 3), (0.150, 6)):
            inputs = [(u, TS)] * n_in
            runs = timeit.repeat(lambda: pred.predict(x, tau, inputs), number=repeat, repeat=5)  # noqa: B023
            print("| %s | %.0f | %d | %.1f |" % (name, tau * 1e3, n_in, 1e6 * sorted(runs)[2] / repeat))
    # the node's whole work per UAV odometry: accept it, predict the UAV and the obstacle
    core = StateEstimatorCore(P, {"predictor": "rollout"})
    for k in range(1, 6):
        core.on_command(k, k * TS, u, TS)
    core.on_loopback(3, 3 * TS, u, TS, 3 * TS + 0.067)
    ob = OdometrySample(0.0, np.array([1.0, 0, 1]), np.array([-2.0, 0, 3]), 0.0, 0.0, 0.0, True)
    core.on_obstacle_odometry(ob, 0.1)
    clock = [0.2]

    def step():
        clock[0] += 1e-6
        core.on_uav_odometry(OdometrySample(clock[0], x[0:3], x[3:6], x[6], x[7], 0.0, True), clock[0])
        core.predict_uav(clock[0])
        core.predict_obstacle(clock[0])

    runs = timeit.repeat(step, number=repeat // 4, repeat=5)
    print("| core: odometry + UAV and obstacle prediction (rollout) | 67 | 3 | %.1f |"
          % (1e6 * sorted(runs)[2] / (repeat // 4)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plant", choices=("model", "sim", "both"), default="both")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--delays", default="33,67,100,150", help="closed-loop delays [ms], split evenly up/down")
    ap.add_argument("--jitter", type=float, default=20.0, help="extra 67 ms row with +-jitter/2 per direction [ms]")
    a = ap.parse_args(argv)
    plants = []
    if a.plant in ("model", "both"):
        plants.append(ModelPlant)
    if a.plant in ("sim", "both"):
        try:
            SimPlant(Tracker().start())
            plants.append(SimPlant)
        except (ImportError, AttributeError, TypeError) as e:
            print("sim plant unavailable (%s: %s); model only" % (type(e).__name__, e), file=sys.stderr)
    table_errors(plants, [int(d) for d in a.delays.split(",")], a.duration, a.jitter)
    table_timing()


if __name__ == "__main__":
    main()
