"""What the edge's two producers cost, part by part: the state estimator (100 Hz odometry) and the
trajectory generator (a 76-point horizon at 30 Hz).

ROS-free tables (no master; genpy messages only): a recorded-like stream is replayed as fast as
possible through the code under test and every part is timed with ``time.thread_time`` per call:

- estimator, per UAV odometry: Odometry deserialisation (genpy, its 2 x 36 covariances),
  ``odometry_from_msg``, ``on_uav_odometry`` (of which the stamp gate and limits, the disturbance
  observer), ``predict_uav`` (of which the rollout), the obstacle prediction, building the
  PredictedState messages the node publishes and serialising them (what rospy's publish does
  before it writes); per obstacle odometry, per cmd_stamped and per cmd_old the same steps.
  The stream: the fast circle (1 m, 0.5 m/s) at 100 Hz odometry, commands every Ts with
  loop-backs 67 ms after their stamp (30 ms up), an obstacle odometry at 100 Hz that is inactive
  but for one 1.5 s throw, as a scenario-2 flight sends them.
- trajectory generator, per tick: ``ReferenceClock.tick``, ``sample_horizon``, the message, its
  serialisation.

``--ros``: the nodes themselves on a private rosmaster (a free port), fed the same stream in real
time by this process, their CPU read from /proc over ``--duration`` seconds (after 2 s of
warm-up). This process also runs the mpc's side of the predictions in a separate process (the
mpc node's subscriber callbacks: mpc_ros.state_from_msg, MpcCore.on_state), so the table shows
what 100 Hz predictions cost the estimator and the mpc together. The row ``after, UAV at 30 Hz``
publishes only every third UAV prediction: the rate an on-demand estimator would publish at.

``--compare DIR`` runs everything also for the package copy in DIR (a directory with the
package's ``src/`` and ``nodes/``, e.g. a copy made before a change), alternating the variants,
``--runs`` times (default 3), and prints the medians side by side.

    python src/paced5g_control/bench/bench_producers.py [--compare DIR] [--ros] [--runs 3] [--duration 20]
"""
import argparse
import functools
import io
import json
import math
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from importlib.machinery import SourceFileLoader

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
PKG = os.path.dirname(HERE)
TS = 1.0 / 30.0
D_UP, D_DOWN = 0.030, 0.037    # the default profile's link, one way [s]


# --- the recorded-like stream ------------------------------------------------------------------
def stream(duration, seed=1):
    """Edge events in arrival order: (t_edge, kind, payload). kinds: "uav", "obstacle" (odometry
    payload (stamp, p, v, (roll, pitch), active)), "cmd", "loopback" ((seq, stamp, u, onboard))."""
    rng = np.random.default_rng(seed)
    r, w, z = 1.0, 0.5, 0.8
    m, g = 0.027, 9.81
    ev = []
    for k in range(int(duration / TS)):
        t = k * TS
        a = np.array([-r * w * w * math.sin(w * t), -r * w * w * math.cos(w * t), g])
        thrust = m * float(np.linalg.norm(a)) * (1.0 + rng.normal(0, 0.01))
        u = (thrust, math.asin(-a[1] / np.linalg.norm(a)) + rng.normal(0, 0.01), math.atan2(a[0], a[2]))
        ev.append((t, "cmd", (k + 1, t, u, 0.0)))
        ev.append((t + D_DOWN + D_UP + rng.uniform(0, 0.004), "loopback", (k + 1, t, u, t + D_DOWN)))
    throw = (duration * 0.4, duration * 0.4 + 1.5)
    for i in range(int(duration / 0.01)):
        t = i * 0.01
        p = (r * math.sin(w * t), r * math.cos(w * t), z)
        v = (r * w * math.cos(w * t), -r * w * math.sin(w * t), 0.0)
        arrive = t + D_UP + rng.uniform(0, 0.002)
        ev.append((arrive, "uav", (t, p, v, (0.01, -0.02), True)))
        if throw[0] <= t < throw[1]:
            s = t - throw[0]
            ob = ((2.0 - 2.0 * s, 0.0, 0.5 + 4.0 * s - 4.905 * s * s), (-2.0, 0.0, 4.0 - 9.81 * s), True)
        else:
            ob = ((2.0, 0.0, 0.1), (0.0, 0.0, 0.0), False)
        ev.append((arrive + 1e-5, "obstacle", (t, ob[0], ob[1], (0.0, 0.0), ob[2])))
    ev.sort(key=lambda e: e[0])
    return ev


def odometry_msg(pay, child):
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_msgs.rotations import euler_zyx_to_quaternion

    stamp, p, v, (roll, pitch), active = pay
    o = Odometry()
    o.header.stamp, o.header.frame_id, o.child_frame_id = rospy.Time.from_sec(stamp), "world", child
    o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = p
    q = euler_zyx_to_quaternion(0.0, pitch, roll)
    o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z, o.pose.pose.orientation.w = q
    o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z = v
    cov = [0.0] * 36
    cov[0] = 0.0 if active else -1.0
    o.pose.covariance = cov
    return o


def command_msg(pay):
    import rospy

    from paced5g_msgs.msg import ControlStamped

    seq, stamp, u, onboard = pay
    c = ControlStamped(seq=seq, thrust=u[0], roll=u[1], pitch=u[2], duration=TS)
    c.header.stamp = rospy.Time.from_sec(stamp)
    c.onboard_stamp = rospy.Time.from_sec(onboard)
    return c


def serialised(msg):
    b = io.BytesIO()
    msg.serialize(b)
    return b.getvalue()


# --- ROS-free timing (a child process per variant) ---------------------------------------------
class Timer:
    def __init__(self):
        self.calls = {}

    def time(self, part, fn, *a, **kw):
        t0 = time.thread_time_ns()
        out = fn(*a, **kw)
        self.calls.setdefault(part, []).append(time.thread_time_ns() - t0)
        return out

    def wrap(self, obj, name, part):
        fn = getattr(obj, name)

        @functools.wraps(fn)
        def timed(*a, **kw):
            return self.time(part, fn, *a, **kw)
        setattr(obj, name, timed)

    def summary(self, duration):
        return {k: {"n": len(v), "p50_us": statistics.median(v) / 1e3, "mean_us": statistics.mean(v) / 1e3,
                    "per_s_ms": sum(v) / 1e6 / duration} for k, v in self.calls.items()}


def _pkg_dir():
    """The package copy under test: the one paced5g_control is imported from (its PYTHONPATH)."""
    import paced5g_control
    return os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(paced5g_control.__file__))))


def _node(name):
    return SourceFileLoader("bench_" + name, os.path.join(_pkg_dir(), "nodes", name)).load_module()


def _shipped():
    from paced5g_control.config_files import shipped
    return shipped(os.path.join(_pkg_dir(), "config"))


def estimator_parts(duration):
    """Per-call times of the estimator's parts on the stream, as the node runs them."""
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_control.estimation_core import StateEstimatorCore
    from paced5g_control.odometry import odometry_from_msg
    from paced5g_msgs.msg import ControlStamped, DelayEstimate

    node = _node("state_estimator")
    sh = _shipped()
    core = StateEstimatorCore(sh.uav_model, sh.state_estimator, sh.nmpc)
    T = Timer()
    T.wrap(core, "_accept", "uav + obstacle odometry: of which stamp gate + limits")
    T.wrap(core.observer, "update", "uav odometry: of which disturbance observer")
    T.wrap(core.predictor, "predict", "uav odometry: of which rollout")
    T.wrap(core.delay, "update", "cmd_old: of which delay estimator")
    T.wrap(core.clock, "add", "cmd_old: of which clock offset")
    try:
        from paced5g_control import estimator_ros as er
        msgs = {"uav": er.prediction_msg(), "obstacle": er.prediction_msg(), "delay": DelayEstimate()}

        def build(kind, pred, made, mstamp):
            return er.fill_prediction(msgs[kind], pred, made, mstamp)

        def delay_msg(tau_new, seq, arrival):
            return er.fill_delay(msgs["delay"], core, tau_new, seq, arrival)
        if hasattr(core, "obstacles_to_publish"):   # issue #17: every ball's track in one message
            msgs["obstacle"] = er.obstacles_msg()
            fill_one = build

            def build(kind, pred, made, mstamp):
                if kind != "obstacle":
                    return fill_one(kind, pred, made, mstamp)
                return er.fill_obstacles(msgs["obstacle"], pred, made, lambda _id, _stamp: mstamp)
            obstacle = core.obstacles_to_publish
        else:
            obstacle = core.obstacle_to_publish
    except ImportError:     # the package before issue #16: the node built new messages
        def build(kind, pred, made, mstamp):
            x = pred.x
            return node.StateEstimatorNode._to_msg(pred, made, mstamp, x[6] if kind == "uav" else 0.0,
                                                   x[7] if kind == "uav" else 0.0)

        def delay_msg(tau_new, seq, arrival):
            d = core.delay
            out = DelayEstimate(tau_new=tau_new, tau_hat=d.tau_hat, samples=d.samples, rejected=d.rejected,
                                cmd_seq=seq, method=d.method, changes=d.changes, clock_offset=core.clock_offset,
                                clock_offset_error=core.clock_offset_error, clock_synced=core.clock_synced)
            out.header.stamp = rospy.Time.from_sec(arrival)
            return out
        obstacle = core.predict_obstacle
    events = [(t, kind, serialised(odometry_msg(p, kind) if kind in ("uav", "obstacle") else command_msg(p)))
              for t, kind, p in stream(duration)]
    stamp_o = None
    for t, kind, data in events:
        if kind in ("uav", "obstacle"):
            msg = T.time(kind + " odometry: deserialise", Odometry().deserialize, data)
            sample, reason = T.time(kind + " odometry: odometry_from_msg", odometry_from_msg, msg)
            if kind == "obstacle":
                kw = {"obstacle_id": 0} if hasattr(core, "predict_obstacles") else {}
                if T.time("obstacle odometry: on_obstacle_odometry", core.on_obstacle_odometry, sample, t, reason,
                          **kw):
                    stamp_o = msg.header.stamp
                continue
            if not T.time("uav odometry: on_uav_odometry", core.on_uav_odometry, sample, t, reason):
                continue
            now = t + 2e-4
            uav = T.time("uav odometry: predict_uav", core.predict_uav, now)
            ob = T.time("uav odometry: obstacle prediction", obstacle, now)
            made = rospy.Time.from_sec(now)
            out = [T.time("uav odometry: PredictedState (uav)", build, "uav", uav, made, msg.header.stamp)]
            if ob is not None:
                out.append(T.time("uav odometry: obstacle message", build, "obstacle", ob, made,
                                  stamp_o or rospy.Time(0)))
            for m in out:
                T.time("uav odometry: serialise", serialised, m)
        else:
            topic = "cmd_stamped" if kind == "cmd" else "cmd_old"
            msg = T.time(topic + ": deserialise", ControlStamped().deserialize, data)
            cmd = node._command(msg)
            if kind == "cmd":
                T.time("cmd_stamped: on_command", core.on_command, *cmd, health=msg.health)
            else:
                tau_new, _ = T.time("cmd_old: on_loopback", core.on_loopback, *cmd, arrival=t,
                                    onboard_stamp=msg.onboard_stamp.to_sec())
                m = T.time("cmd_old: DelayEstimate", delay_msg, tau_new, msg.seq, t)
                T.time("cmd_old: serialise", serialised, m)
    return T.summary(duration)


def trajectory_parts(duration):
    import rospy
    from geometry_msgs.msg import Point, Vector3

    from paced5g_control.reference_clock import ReferenceClock
    from paced5g_control.trajectory import make_shape
    from paced5g_msgs.msg import ReferenceHorizon, ReferencePoint

    sh = _shipped()
    cfg, nm = sh.trajectory_generator, sh.nmpc
    clock = ReferenceClock(cfg, make_shape(cfg), 0.0, sh.state_estimator.limits)
    clock.on_odometry(0.0, (0.0, 1.0, 0.0))
    clock.start(0.0)
    n, dt = cfg.points(nm), nm.Ts
    try:
        from paced5g_control.trajectory_ros import fill_horizon, horizon_msg
        msg = horizon_msg(dt, cfg.shape)

        def build(stamp, h):
            return fill_horizon(msg, stamp, *h)
    except ImportError:     # before issue #16: a new message every tick
        def build(stamp, h):
            m = ReferenceHorizon(dt=dt, shape=cfg.shape)
            m.header.stamp, m.header.frame_id = stamp, "world"
            m.points = [ReferencePoint(Point(*pi), Vector3(*vi), Vector3(*ai)) for pi, vi, ai in zip(*h)]
            return m
    T = Timer()
    for k in range(int(duration / dt)):
        t = k * dt
        if not 0.4 * duration < t < 0.4 * duration + 1.0:     # one 1 s outage: pause and rejoin
            clock.on_loopback(t)
        clock.on_odometry(t, clock.reference(t)[0] + [0.0, 0.0, -0.01], t, None)
        T.time("tick", clock.tick, t)
        h = T.time("sample_horizon", clock.sample_horizon, t, dt, n)
        m = T.time("ReferenceHorizon", build, rospy.Time.from_sec(1000.0 + t), h)
        T.time("serialise", serialised, m)
    return T.summary(duration)


# --- node CPU on a private master ---------------------------------------------------------------
def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cpu(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_node(name, every):
    """--run-node: the node as its main() runs it (this package copy), publishing only every
    ``every``-th UAV prediction when ``every`` > 1 (the on-demand rate)."""
    import rospy
    if name == "rospy_floor":
        _rospy_floor()
        return
    mod = _node(name)
    if name != "state_estimator" or every <= 1:
        sys.argv = [sys.argv[0]]
        mod.main()
        return
    rospy.init_node("state_estimator")
    node = mod.StateEstimatorNode()
    publish, count = node.pub_uav.publish, [0]

    def thinned(m):
        count[0] += 1
        if count[0] % every == 0:
            publish(m)
    node.pub_uav.publish = thinned
    rospy.spin()


def _rospy_floor():
    """The estimator's four subscriptions with callbacks that do nothing: what rospy itself costs
    for its input (receive threads, deserialisation, dispatch)."""
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_msgs.msg import ControlStamped
    rospy.init_node("state_estimator")
    for topic, cls in (("uav/odometry", Odometry), ("obstacle/odometry", Odometry), ("cmd_stamped", ControlStamped),
                       ("cmd_old", ControlStamped)):
        rospy.Subscriber(topic, cls, lambda _m: None, queue_size=20, tcp_nodelay=True)
    rospy.spin()


def run_mpc_side(out_path):
    """--run-mpc-side: the mpc node's subscriber side of the predictions (its callbacks, as
    nodes/mpc runs them), recording each UAV prediction's age on arrival."""
    import threading

    import rospy

    from paced5g_control.config_files import node_params
    from paced5g_control.mpc_core import MpcCore
    from paced5g_control.mpc_ros import state_from_msg
    from paced5g_msgs.msg import PredictedState
    rospy.init_node("mpc")
    p = node_params("mpc", rospy.get_param, rospy.logwarn)
    core, lock, fresh, ages = MpcCore(p["mpc"], p["nmpc"], p["uav_model"]), threading.Lock(), threading.Event(), []

    def on_state(msg):
        arrival = rospy.get_time()
        with lock:
            core.on_state(state_from_msg(msg), arrival)
        fresh.set()
        ages.append(arrival - msg.header.stamp.to_sec())

    try:                # issue #17: every ball's track on obstacles/predicted_state
        from paced5g_control.mpc_ros import obstacles_from_msg
        from paced5g_msgs.msg import PredictedObstacles
        topic, cls, take, convert = "obstacles/predicted_state", PredictedObstacles, core.on_obstacles, obstacles_from_msg
    except ImportError:
        topic, cls, take, convert = "obstacle/predicted_state", PredictedState, core.on_obstacle, state_from_msg

    def on_obstacle(msg):
        arrival = rospy.get_time()
        with lock:
            take(convert(msg), arrival)
    rospy.Subscriber("uav/predicted_state", PredictedState, on_state, queue_size=1, tcp_nodelay=True)
    rospy.Subscriber(topic, cls, on_obstacle, queue_size=1, tcp_nodelay=True)
    rospy.on_shutdown(lambda: json.dump({"ages": ages[50:]}, open(out_path, "w")))
    rospy.spin()


class Graph:
    """A private rosmaster with the package's config loaded, and this process as the drone."""

    def __init__(self):
        self.port = _free_port()
        self.env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % self.port, ROS_IP="127.0.0.1")
        self.master = subprocess.Popen(["rosmaster", "--core", "-p", str(self.port)], env=self.env,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.environ.update(ROS_MASTER_URI=self.env["ROS_MASTER_URI"], ROS_IP="127.0.0.1")
        import rosgraph
        import rospy
        deadline = time.monotonic() + 15
        while not rosgraph.is_master_online():
            if time.monotonic() > deadline:
                raise RuntimeError("rosmaster did not start")
            time.sleep(0.1)
        self.config(PKG)
        rospy.init_node("bench_producers", disable_signals=True)
        from nav_msgs.msg import Odometry

        from paced5g_msgs.msg import ControlStamped, ReferenceHorizon
        kw = {"queue_size": 50, "tcp_nodelay": True}
        self.pubs = {"uav": rospy.Publisher("uav/odometry", Odometry, **kw),
                     "obstacle": rospy.Publisher("obstacle/odometry", Odometry, **kw),
                     "cmd": rospy.Publisher("cmd_stamped", ControlStamped, **kw),
                     "loopback": rospy.Publisher("cmd_old", ControlStamped, **kw)}
        self.got = {"reference": 0}
        rospy.Subscriber("reference", ReferenceHorizon, lambda _m: self.got.__setitem__("reference", 1 + self.got["reference"]))

    @staticmethod
    def config(pkg_dir):
        """The package copy's own config files at the root (a section replaced whole)."""
        import rosparam
        for f in ("model.yaml", "nmpc.yaml", "estimator.yaml", "mpc.yaml", "trajectory.yaml"):
            for params, ns in rosparam.load_file(os.path.join(pkg_dir, "config", f)):
                for section in params:
                    try:
                        rosparam.delete_param("/" + section, verbose=False)
                    except Exception:   # noqa: BLE001 (not there yet)
                        pass
                rosparam.upload_params(ns, params)

    def node(self, name, pkg_dir, every=1):
        self.config(pkg_dir)
        env = dict(self.env, PYTHONPATH=os.path.join(pkg_dir, "src") + os.pathsep + self.env.get("PYTHONPATH", ""))
        return subprocess.Popen([sys.executable, os.path.abspath(__file__), "--run-node", name, "--every", str(every),
                                 "__name:=" + name], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def mpc_side(self, out_path):
        return subprocess.Popen([sys.executable, os.path.abspath(__file__), "--run-mpc-side", out_path, "__name:=mpc"],
                                env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def feed(self, duration, warmup, procs):
        """Publish the stream in real time; returns each process's CPU [% of one core] after warm-up."""
        import rospy
        events = stream(duration + warmup + 1.0)
        msgs = [(t, kind, odometry_msg(p, kind) if kind in ("uav", "obstacle") else command_msg(p)) for t, kind, p in events]
        time.sleep(3.0)                        # the nodes start (imports, registration, connections)
        t0 = rospy.get_time()
        shift = lambda m, k: None  # noqa: E731
        cpu0 = w0 = None
        for t, kind, m in msgs:
            while rospy.get_time() - t0 < t:
                time.sleep(0.0005)
            if cpu0 is None and t >= warmup:
                cpu0, w0 = [_cpu(p.pid) for p in procs], time.monotonic()
            if t > warmup + duration:
                break
            base = rospy.Time.from_sec(t0)
            if kind in ("uav", "obstacle"):
                m.header.stamp = base + rospy.Duration.from_sec(m.header.stamp.to_sec())
            else:
                m.header.stamp = base + rospy.Duration.from_sec(m.header.stamp.to_sec())
                m.onboard_stamp = base + rospy.Duration.from_sec(m.onboard_stamp.to_sec()) if kind == "loopback" \
                    else rospy.Time(0)
            shift(m, kind)
            self.pubs[kind].publish(m)
        wall = time.monotonic() - w0
        return [100.0 * (_cpu(p.pid) - c) / wall for p, c in zip(procs, cpu0)]

    def close(self):
        import rospy
        rospy.signal_shutdown("done")
        self.master.terminate()
        self.master.wait(10)


def _stop(proc):
    proc.terminate()          # rospy shuts down on SIGTERM (its handler): the mpc side writes its ages
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def node_cpu(variants, runs, duration, warmup=2.0):
    """{row: [per-run dict]} of the nodes' CPU (and the mpc side's, the predictions' age)."""
    g = Graph()
    rows = {}
    try:
        for _ in range(runs):
            for label, pkg_dir, every in variants:
                out = tempfile.mktemp(suffix=".json")
                est, mpc = g.node("state_estimator" if every else "rospy_floor", pkg_dir, every), g.mpc_side(out)
                c_est, c_mpc = g.feed(duration, warmup, [est, mpc])
                _stop(est)
                _stop(mpc)
                ages = json.load(open(out))["ages"] if os.path.exists(out) else []
                rows.setdefault(("state_estimator", label), []).append(
                    {"node": c_est, "mpc side": c_mpc, "age p50 ms": 1e3 * statistics.median(ages) if ages else math.nan,
                     "age p99 ms": 1e3 * float(np.percentile(ages, 99)) if ages else math.nan})
                if every == 1:      # the generator: once per package copy
                    tg = g.node("trajectory_generator", pkg_dir)
                    (c_tg,) = g.feed(duration, warmup, [tg])
                    _stop(tg)
                    rows.setdefault(("trajectory_generator", label), []).append({"node": c_tg})
    finally:
        g.close()
    return rows


# --- the tables -----------------------------------------------------------------------------------
def child(pkg_dir, what, duration):
    env = dict(os.environ, PYTHONPATH=os.path.join(pkg_dir, "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", what, "--duration", str(duration)],
                         env=env, check=True, stdout=subprocess.PIPE).stdout
    return json.loads(out.decode().strip().splitlines()[-1])


def _median_runs(runs, part, key):
    vals = [r[part][key] for r in runs if part in r]
    return statistics.median(vals) if vals else None


def print_parts(title, results, duration):
    labels = list(results)
    parts = []
    for lab in labels:
        for r in results[lab]:
            parts.extend(p for p in r if p not in parts)
    print("\n%s (%g s of stream, medians of %d runs; us per call p50, and ms of CPU per second of flight)"
          % (title, duration, len(results[labels[0]])))
    print("| part | " + " | ".join("%s calls/s | %s p50 us | %s ms/s" % (lab, lab, lab) for lab in labels) + " |")
    print("|---|" + "---:|---:|---:|" * len(labels))
    totals = dict.fromkeys(labels, 0.0)
    for part in parts:
        cells = []
        for lab in labels:
            p50, per_s = _median_runs(results[lab], part, "p50_us"), _median_runs(results[lab], part, "per_s_ms")
            n = _median_runs(results[lab], part, "n")
            cells.append("-" if n is None else "%.0f" % (n / duration))
            cells.append("-" if p50 is None else "%.1f" % p50)
            cells.append("-" if per_s is None else "%.2f" % per_s)
            if per_s is not None and "of which" not in part:
                totals[lab] += per_s
        print("| %s | %s |" % (part, " | ".join(cells)))
    print("| **total (not counting the 'of which' rows)** | " + " | ".join(
        " | | **%.2f** (%.1f %% of a core)" % (totals[lab], totals[lab] / 10.0) for lab in labels) + " |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--compare", help="also run the package copy in this directory (its src/ and nodes/): 'before'")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--ros", action="store_true", help="also the nodes' CPU on a private rosmaster (real time)")
    ap.add_argument("--no-parts", action="store_true", help="skip the ROS-free tables")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--run-node", help=argparse.SUPPRESS)
    ap.add_argument("--every", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--run-mpc-side", help=argparse.SUPPRESS)
    args, _ros_args = ap.parse_known_args(argv)
    if args.child:
        fn = {"estimator": estimator_parts, "trajectory": trajectory_parts}[args.child]
        print(json.dumps(fn(args.duration)))
        return 0
    if args.run_node:
        run_node(args.run_node, args.every)
        return 0
    if args.run_mpc_side:
        run_mpc_side(args.run_mpc_side)
        return 0
    variants = ([("before", os.path.abspath(args.compare))] if args.compare else []) + [("after", PKG)]
    if not args.no_parts:
        for what, title in (("estimator", "State estimator, per call"), ("trajectory", "Trajectory generator, per tick")):
            results = {lab: [] for lab, _ in variants}
            for _ in range(args.runs):
                for lab, d in variants:
                    results[lab].append(child(d, what, args.duration))
            print_parts(title, results, args.duration)
    if args.ros:
        rows = node_cpu([(lab, d, 1) for lab, d in variants] + [("after, UAV at 30 Hz", PKG, 3),
                                                                ("rospy alone (its 4 subscriptions)", PKG, 0)],
                        args.runs, args.duration)
        print("\nNodes on a private master, fed in real time (%g s after 2 s warm-up; medians of %d runs; CPU in %% "
              "of one core; age: a UAV prediction's arrival at the mpc side minus its header.stamp)"
              % (args.duration, args.runs))
        print("| node | variant | node CPU % | mpc side CPU % | sum % | age p50 ms | age p99 ms |")
        print("|---|---|---:|---:|---:|---:|---:|")
        for (node, label), runs in rows.items():
            med = {k: statistics.median([r[k] for r in runs]) for k in runs[0]}
            if node == "state_estimator":
                print("| %s | %s | %.1f | %.1f | %.1f | %.2f | %.2f |" % (
                    node, label, med["node"], med["mpc side"], med["node"] + med["mpc side"], med["age p50 ms"],
                    med["age p99 ms"]))
            else:
                print("| %s | %s | %.1f | | | | |" % (node, label, med["node"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
