"""The drones' side for bench_edge.py: recorded odometry up, every flown command looped back.

paced5g_control/bench/bench_edge.py runs N edge graphs (no simulator) and this one process as
the N drones. It lives here, in the test bench's package, because it needs the tunnel's library
endpoint and the simulator's closed loop, which paced5g_control may not import
(docs/structure.md); the bench starts it as a program.

``record``: fly the shipped reference ROS-free (paced5g_sim.closed_loop, the simulator as plant,
its default mismatch preset, the link's delays) and write its true state at the MPC's ticks,
resampled to 100 Hz (position and world velocity interpolated, attitude from the commanded
roll and pitch), to an .npz: a recorded flight without a master. ``--bag`` takes a mission's
edge.bag instead (its /uav/odometry as received).

``feed``: one onboard paced5g_tunnel Endpoint per edge (its UDP port and key), one thread
pacing all of them: every 10 ms the recorded odometry of each drone (played from its first
command on, so it runs with the edge's reference, whose clock starts at the first command) and
an inactive obstacle, stamped with this machine's clock (the drone's, offset 0) and sent
``--up`` later; each command with health OPTIMAL or DEGRADED (what the onboard arbiter flies)
comes back as cmd_old with ``onboard_stamp`` = its arrival + ``--down``, sent ``--down + --up``
after it arrived, so the estimator's delay and clock-offset estimates work as in flight. Only
the Endpoint API is used (send, handler, start, close), never wire bytes. On SIGINT/SIGTERM it
writes per drone the commands it got (arrival on the monotonic clock, mode, health) to ``--out``.

    python src/paced5g_sim/bench/edge_feeder.py record --out ODOM.npz [--bag edge.bag]
    python src/paced5g_sim/bench/edge_feeder.py feed --odometry ODOM.npz --edge PORT KEY [--edge ...] --out F.json
"""
import argparse
import heapq
import json
import math
import os
import signal
import sys
import threading
import time

import numpy as np
import yaml

from paced5g_msgs.modes import HEALTH_BLIND
from paced5g_msgs.rotations import euler_zyx_to_quaternion
from paced5g_tunnel import keyfile, loopback, rosio
from paced5g_tunnel.config import TunnelConfig
from paced5g_tunnel.endpoint import Endpoint

RATE = 100.0                 # [Hz] odometry, as the mocap
ONBOARD_YAML = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "paced5g_tunnel", "config",
                            "onboard.yaml")


# ---------------------------------------------------------------------------------- recording
def record_closed_loop(path, delay_up, delay_down, periods=3):
    """Fly the shipped shape (``periods`` laps of a circle, else 30 s) and write the .npz."""
    from paced5g_control.config_files import raw_sections, shipped
    from paced5g_sim.closed_loop import LoopConfig, run

    traj = shipped().trajectory_generator
    lap = 2.0 * math.pi * traj.radius / traj.speed if traj.shape == "fast_circle" else 0.0
    duration = periods * lap if lap else 30.0
    res = run(LoopConfig(duration=duration, plant="sim", delay_up=delay_up, delay_down=delay_down,
                         trajectory=raw_sections()["trajectory_generator"]))
    t = np.arange(0.0, res.t[-1], 1.0 / RATE)
    p = np.column_stack([np.interp(t, res.t, res.position[:, k]) for k in range(3)])
    vel = np.gradient(res.position, res.t, axis=0)
    v = np.column_stack([np.interp(t, res.t, vel[:, k]) for k in range(3)])
    roll, pitch = np.interp(t, res.t, res.commands[:, 1]), np.interp(t, res.t, res.commands[:, 2])
    q = np.array([euler_zyx_to_quaternion(r, th, 0.0) for r, th in zip(roll, pitch)])
    # past the end, play again from the end of the first lap: the reference is there again then
    np.savez(path, t=t, p=p, v=v, q=q, loop_from=lap if lap else 0.0, source="closed_loop sim %.1f s" % duration)
    return len(t)


def record_bag(path, bag_path, topic="/uav/odometry"):
    """The odometry of a mission's edge.bag (header stamps from its first message)."""
    import rosbag

    rows = []
    with rosbag.Bag(bag_path) as bag:
        for _, m, _ in bag.read_messages(topics=[topic]):
            po, tw, o = m.pose.pose.position, m.twist.twist.linear, m.pose.pose.orientation
            rows.append((m.header.stamp.to_sec(), po.x, po.y, po.z, tw.x, tw.y, tw.z, o.x, o.y, o.z, o.w))
    if len(rows) < 10:
        raise SystemExit("%s: only %d messages on %s" % (bag_path, len(rows), topic))
    a = np.array(rows)
    np.savez(path, t=a[:, 0] - a[0, 0], p=a[:, 1:4], v=a[:, 4:7], q=a[:, 7:11], loop_from=0.0,
             source="bag %s" % os.path.basename(bag_path))
    return len(rows)


class Recording:
    """The recorded odometry, looked up by play time."""

    def __init__(self, path):
        d = np.load(path)
        self.t, self.p, self.v, self.q = d["t"], d["p"], d["v"], d["q"]
        self.loop_from = float(d["loop_from"])
        self.source = str(d["source"])
        self.end = float(self.t[-1])

    def at(self, s):
        """Index of the sample at play time ``s`` [s]; past the end it wraps to ``loop_from``."""
        span = self.end - self.loop_from
        if s > self.end and span > 0:
            s = self.loop_from + math.fmod(s - self.loop_from, span)
        return min(int(np.searchsorted(self.t, s)), len(self.t) - 1)


# ---------------------------------------------------------------------------------- feeding
class Drone:
    """One onboard endpoint and what it got."""

    def __init__(self, index, port, key_path, feeder):
        with open(ONBOARD_YAML) as f:
            params = yaml.safe_load(f)["udp_tunnel"]
        params.update(peer="127.0.0.1:%d" % port, listen="127.0.0.1:0", key_file=key_path)
        self.cfg = TunnelConfig.from_dict(params)
        self.codecs = rosio.codecs_for(self.cfg.topics)
        self.ids = {t.name: t.id for t in self.cfg.topics}
        self.index, self.feeder = index, feeder
        self.first_cmd = None            # monotonic time of the first command (the reference's start)
        self.commands = []               # (arrival monotonic, mode, health)
        self.loopbacks = self.odometry = self.odometry_obstacle = 0
        self.drops = {}
        psk = keyfile.load_key(self.cfg.key_file, self.cfg.key_env)
        self.ep = Endpoint(self.cfg, psk, handler=self.on_message, codecs=self.codecs)
        self.uav, self.ball = self.codecs[self.ids["uav/odometry"]].cls(), self.codecs[self.ids["obstacle/odometry"]].cls()
        for m, child in ((self.uav, "uav"), (self.ball, "obstacle")):
            m.header.frame_id, m.child_frame_id = "world", child
        self.ball.pose.pose.orientation.w = 1.0
        self.ball.pose.pose.position.z = -5.0
        self.ball.pose.covariance = [-1.0] + [0.0] * 35     # inactive (docs/interfaces.md)

    def on_message(self, topic, obj, payload, delivery):
        """The endpoint's receive thread: a command arrived."""
        if topic.name != self.cfg.command_topic:
            return False
        now = time.monotonic()
        if self.first_cmd is None:
            self.first_cmd = now
        self.commands.append((now, int(obj.mode), int(obj.health)))
        if obj.health == HEALTH_BLIND:                    # refused onboard: not flown, not looped back
            return True
        f = self.feeder
        back = loopback.with_onboard_stamp(payload, time.time() + f.down, drop=self._drop)
        if back is not None:
            f.later(now + f.down + f.up, self._send, self.ids[self.cfg.loopback_topic], back, "loopbacks")
        return True

    def _drop(self, reason):
        self.drops[reason] = self.drops.get(reason, 0) + 1

    def _send(self, topic_id, payload, counter):
        if self.ep.send(topic_id, payload):
            setattr(self, counter, getattr(self, counter) + 1)

    def sample(self, now, wall, rec):
        """The odometry measured now (the recording at its play time), encoded."""
        s = 0.0 if self.first_cmd is None else now - self.first_cmd
        i = rec.at(s)
        secs = int(wall)
        for m in (self.uav, self.ball):
            m.header.stamp.secs, m.header.stamp.nsecs = secs, int((wall - secs) * 1e9)
        pp, tw, o = self.uav.pose.pose.position, self.uav.twist.twist.linear, self.uav.pose.pose.orientation
        pp.x, pp.y, pp.z = (float(c) for c in rec.p[i])
        tw.x, tw.y, tw.z = (float(c) for c in rec.v[i])
        o.x, o.y, o.z, o.w = (float(c) for c in rec.q[i])
        enc = self.codecs[self.ids["uav/odometry"]].encode
        return enc(self.uav), enc(self.ball)

    def summary(self):
        return {"commands": self.commands, "loopbacks": self.loopbacks, "odometry": self.odometry,
                "odometry_obstacle": self.odometry_obstacle,
                "first_command": self.first_cmd, "loopback_drops": self.drops, "tunnel": self.ep.snapshot()}


class Feeder:
    """The pacing thread: odometry every 1/RATE on a fixed grid, delayed sends from a heap."""

    def __init__(self, rec, up, down):
        self.rec, self.up, self.down = rec, up, down
        self.drones = []
        self._heap, self._n = [], 0
        self._cv = threading.Condition()
        self.stop = threading.Event()
        self.late = 0                      # ticks that started more than one period late

    def later(self, due, fn, *args):
        with self._cv:
            self._n += 1
            heapq.heappush(self._heap, (due, self._n, fn, args))
            self._cv.notify()

    def run(self):
        period = 1.0 / RATE
        next_tick = time.monotonic()
        while not self.stop.is_set():
            now = time.monotonic()
            if now >= next_tick:
                if now - next_tick > period:
                    self.late += 1
                    next_tick = now               # no burst to catch up: the mocap would not either
                self._tick(now)
                next_tick += period
            self._due(time.monotonic())
            with self._cv:
                wake = min(next_tick, self._heap[0][0] if self._heap else next_tick)
                self._cv.wait(max(0.0, wake - time.monotonic()))

    def _tick(self, now):
        wall = time.time()
        for d in self.drones:
            uav, ball = d.sample(now, wall, self.rec)
            self.later(now + self.up, d._send, d.ids["uav/odometry"], uav, "odometry")
            self.later(now + self.up, d._send, d.ids["obstacle/odometry"], ball, "odometry_obstacle")

    def _due(self, now):
        while True:
            with self._cv:
                if not self._heap or self._heap[0][0] > now:
                    return
                _, _, fn, args = heapq.heappop(self._heap)
            fn(*args)


def feed(args):
    rec = Recording(args.odometry)
    f = Feeder(rec, args.up, args.down)
    stop = f.stop
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        for i, (port, key) in enumerate(args.edge):
            d = Drone(i, int(port), key, f)
            f.drones.append(d)
            d.ep.start()
        print("edge_feeder: %d drones, odometry %s (%d samples, %.1f s)" % (
            len(f.drones), rec.source, len(rec.t), rec.end), flush=True)
        t_end = time.monotonic() + args.duration
        runner = threading.Thread(target=f.run, name="feeder", daemon=True)
        runner.start()
        while not stop.wait(0.2) and time.monotonic() < t_end:
            pass
        stop.set()
        with f._cv:
            f._cv.notify()
        runner.join(2.0)
    finally:
        for d in f.drones:
            d.ep.close()
    out = {"late_ticks": f.late, "drones": [d.summary() for d in f.drones], "source": rec.source}
    with open(args.out + ".tmp", "w") as fh:
        json.dump(out, fh)
    os.replace(args.out + ".tmp", args.out)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("--out", required=True)
    r.add_argument("--bag", help="a mission's edge.bag: its /uav/odometry instead of a closed-loop flight")
    r.add_argument("--up", type=float, default=0.015)
    r.add_argument("--down", type=float, default=0.015)
    f = sub.add_parser("feed")
    f.add_argument("--odometry", required=True)
    f.add_argument("--edge", nargs=2, action="append", required=True, metavar=("PORT", "KEY_FILE"))
    f.add_argument("--out", required=True)
    f.add_argument("--up", type=float, default=0.015, help="odometry and loop-back, drone -> edge [s]")
    f.add_argument("--down", type=float, default=0.015, help="command, edge -> drone [s]")
    f.add_argument("--duration", type=float, default=600.0, help="at most [s] (SIGINT ends it earlier)")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        n = record_bag(args.out, args.bag) if args.bag else record_closed_loop(args.out, args.up, args.down)
        print("edge_feeder: wrote %d odometry samples to %s" % (n, args.out), flush=True)
        return 0
    return feed(args)


if __name__ == "__main__":
    sys.exit(main())
