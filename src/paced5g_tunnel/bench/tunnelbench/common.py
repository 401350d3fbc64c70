"""What every part of the tunnel benchmark shares: configs, timing, percentiles, messages, ports.

Topic ids are those of config/{edge,onboard}.yaml; a command k carries the thrust
THRUST0 + k * THRUST_STEP, which lets the onboard probe match each cmd_vel to its command.
"""
import json
import os
import socket
import time

import yaml

BENCH = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(BENCH, "..", "config")
SCRIPT = os.path.join(BENCH, "bench_tunnel.py")   # probes run as ``bench_tunnel.py --probe ...``
ODOM, CMD = 2, 1
THRUST0, THRUST_STEP = 0.2, 1e-5   # command k carries thrust THRUST0 + k * THRUST_STEP [N]


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


def summary(lat_s):
    return {"n": len(lat_s), "p50": pct(lat_s, 0.5) * 1e3, "p99": pct(lat_s, 0.99) * 1e3}


def params(role, **over):
    with open(os.path.join(CONFIG, role + ".yaml")) as f:
        d = yaml.safe_load(f)["udp_tunnel"]
    d.update(over)
    return d


def cpu_of(pid):
    """user + system CPU seconds of a process."""
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def paced(rate, seconds, fn):
    """Call fn(i) ``rate`` times a second for ``seconds`` (bursts of what is due, 1 ms sleeps)."""
    n = int(rate * seconds)
    t0 = time.monotonic()
    i = 0
    while i < n:
        due = min(n, int((time.monotonic() - t0) * rate) + 1)
        while i < due:
            fn(i)
            i += 1
        time.sleep(0.001 if rate > 500 else max(0.0, t0 + i / rate - time.monotonic()))
    return n


class Messages:
    """Serialized Odometry / ControlStamped with a monotonic send time in header.stamp."""

    def __init__(self):
        from nav_msgs.msg import Odometry

        from paced5g_msgs.msg import ControlStamped
        from paced5g_tunnel.rosio import GenpyCodec

        self.odom, self.cmd = Odometry(), ControlStamped()
        self.odom.header.frame_id = self.cmd.header.frame_id = "world"
        self.odom.child_frame_id = "uav"
        self.cmd.thrust = 0.2649
        self.codec_odom, self.codec_cmd = GenpyCodec(Odometry), GenpyCodec(ControlStamped)

    def make(self, which, seq):
        m = self.odom if which == "odom" else self.cmd
        t = time.monotonic_ns()
        m.header.seq = seq
        m.header.stamp.secs, m.header.stamp.nsecs = divmod(t, 10 ** 9)
        return (self.codec_odom if which == "odom" else self.codec_cmd).encode(m)

    @staticmethod
    def age(msg):
        return (time.monotonic_ns() - msg.header.stamp.to_nsec()) * 1e-9


def free_port(kind=socket.SOCK_DGRAM):
    """A port nobody is bound to on 127.0.0.1 right now (UDP by default, or SOCK_STREAM)."""
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def kernel_drops(port):
    """Datagrams the kernel dropped at the UDP socket bound to ``port`` (receive buffer full)."""
    with open("/proc/net/udp") as f:
        for line in f.readlines()[1:]:
            cols = line.split()
            if int(cols[1].rsplit(":", 1)[1], 16) == port:
                return int(cols[-1])
    return 0


def result_of(p, timeout):
    out, _ = p.communicate(timeout=timeout)
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError("probe printed no result:\n" + out)
    return json.loads(lines[-1])


def bench_configs(tmp, tag, queue_size=None, direct=False):
    """Copies of config/{edge,onboard}.yaml with every topic's queue size and direct_publish set."""
    paths = {}
    for role in ("edge", "onboard"):
        d = params(role)
        for t in d["topics"]:
            if queue_size is not None:
                t["queue_size"] = queue_size
            if t["direction"] == "in" and role == "edge":
                t["direct_publish"] = direct
        paths[role] = os.path.join(tmp, "bench_%s_%s.yaml" % (tag, role))
        with open(paths[role], "w") as f:
            yaml.safe_dump({"udp_tunnel": d}, f)
    return paths
