#!/usr/bin/env python3
"""Latency, throughput and CPU cost of the tunnel on loopback; prints tables.

1. UDP only: two Endpoints in two processes (odometry up at 100 Hz, commands down at 30 Hz,
   genpy messages, decoding included) against raw sockets carrying the same bytes the same
   way. Latency = receive callback - send call (CLOCK_MONOTONIC, shared by the processes).
2. ROS: a probe node on each graph (onboard: publishes uav/odometry 100 Hz, receives
   cmd_stamped; edge: publishes cmd_stamped 30 Hz, receives uav/odometry and cmd_old). Once
   on ONE master with no tunnel (a bare rospy pair; the onboard probe republishes cmd_stamped
   as cmd_old itself), once on TWO masters joined by the two udp_tunnel nodes. Latency =
   receive time - header.stamp (wall clock, one machine). "Added" = tunnel - bare.
3. Sustained rate without loss, per direction: odometry at increasing rates (core endpoints,
   then the ROS path through both nodes with queue sizes 1000), with the CPU time per message
   of the receiving process (core) or of each tunnel node (ROS).

    python src/paced5g_tunnel/bench/bench_tunnel.py [--seconds 15] [--only core|ros|rate]

Needs ROS (rospy, genpy, roscore, roslaunch) and the workspace built (source scripts/env.sh).
"""
import argparse
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "config")
ODOM, CMD, CMD_OLD = 2, 1, 4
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


# ---------------------------------------------------------------- 1. UDP only (core)
def core_side(role, mode, key_hex, peer_port, seconds, out_q=None):
    """One side of the core latency run: role 'edge' or 'onboard', mode 'tunnel' or 'raw'.
    Sends its flow (edge: commands 30 Hz, onboard: odometry 100 Hz), records the other's."""
    from paced5g_tunnel import rosio
    from paced5g_tunnel.config import TunnelConfig
    from paced5g_tunnel.endpoint import Endpoint

    msgs = Messages()
    lat = []
    if mode == "tunnel":
        cfg = TunnelConfig.from_dict(params(role, listen="127.0.0.1:%d" % (peer_port if role == "edge" else 0),
                                            peer="127.0.0.1:%d" % peer_port))
        codecs = rosio.codecs_for(cfg.topics)
        ep = Endpoint(cfg, bytes.fromhex(key_hex),
                      handler=lambda t, obj, payload, d: lat.append(Messages.age(obj)), codecs=codecs).start()
        deadline = time.monotonic() + 10
        while ep.sessions.current is None and time.monotonic() < deadline:
            time.sleep(0.01)
        send = (lambda i: ep.send(ODOM, msgs.make("odom", i))) if role == "onboard" else \
            (lambda i: ep.send(CMD, msgs.make("cmd", i)))
    else:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", peer_port if role == "edge" else 0))
        s.setblocking(False)
        peer = [("127.0.0.1", peer_port)] if role == "onboard" else [None]
        stop = threading.Event()

        def recv_loop():
            while not stop.is_set():
                if select.select([s], [], [], 0.05)[0]:
                    data, addr = s.recvfrom(2048)
                    peer[0] = addr
                    if len(data) >= 12:
                        t = struct.unpack_from("<II", data, 4)   # header.stamp of the serialized message
                        lat.append((time.monotonic_ns() - (t[0] * 10 ** 9 + t[1])) * 1e-9)

        threading.Thread(target=recv_loop, daemon=True).start()
        if role == "onboard":
            s.sendto(b"hello", peer[0])      # let the edge side learn the address, like a NAT
        else:
            while peer[0] is None:
                time.sleep(0.01)
            lat.clear()

        def send(i):
            s.sendto(msgs.make("odom" if role == "onboard" else "cmd", i), peer[0])

    time.sleep(0.5)
    paced(100.0 if role == "onboard" else 30.0, seconds, send)
    time.sleep(0.5)
    if mode == "tunnel":
        ep.close()
    else:
        stop.set()
        s.close()
    result = summary(lat)
    if out_q is not None:
        out_q.put(result)
    return result


def run_core(seconds):
    import multiprocessing as mp

    from paced5g_tunnel import keyfile

    rows = []
    for mode in ("raw", "tunnel"):
        port = free_port()
        key = keyfile.generate_key().hex()
        q = mp.Queue()
        child = mp.Process(target=core_side, args=("edge", mode, key, port, seconds, q))
        child.start()
        time.sleep(0.3)
        down = core_side("onboard", mode, key, port, seconds)   # what the onboard side received
        up = q.get(timeout=seconds + 30)
        child.join(10)
        rows.append((mode, up, down))
    print("\n1. UDP only (no ROS): send call -> receive callback, ms  [%.0f s per mode]" % seconds)
    print("| path | odometry up 100 Hz p50 | p99 | n | command down 30 Hz p50 | p99 | n |")
    print("|---|---|---|---|---|---|---|")
    for mode, up, down in rows:
        print("| %s | %.3f | %.3f | %d | %.3f | %.3f | %d |" % (
            "raw sockets" if mode == "raw" else "tunnel endpoints", up["p50"], up["p99"], up["n"],
            down["p50"], down["p99"], down["n"]))
    (_, ru, rd), (_, tu, td) = rows
    print("| **added by the tunnel** | **%.3f** | **%.3f** | | **%.3f** | **%.3f** | |" % (
        tu["p50"] - ru["p50"], tu["p99"] - ru["p99"], td["p50"] - rd["p50"], td["p99"] - rd["p99"]))
    return rows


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


# ---------------------------------------------------------------- 2./3. ROS probes (worker processes)
def odometry_sent(stats, direction):
    """uav/odometry counters of a TunnelStats message."""
    for tp in stats.topics:
        if tp.topic == "uav/odometry" and tp.direction == direction:
            return {"node_messages": tp.messages, "node_drops": int(sum(tp.drop_counts))}
    return {}


def probe_onboard(args):
    """Onboard graph: odometry publisher following ``--schedule``; cmd_stamped one-way latency;
    in ``--loopback`` mode (no tunnel) it republishes cmd_stamped as cmd_old itself."""
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_msgs.msg import ControlStamped, TunnelStats

    rospy.init_node("bench_onboard_probe")
    from geometry_msgs.msg import Twist

    from paced5g_msgs.crazyflie_cmd import pwm_to_thrust

    lat, stamps, vel_arrival = [], {}, {}
    back = rospy.Publisher("cmd_old", ControlStamped, queue_size=100) if args.loopback else None

    def on_cmd(m):
        now = time.time()
        lat.append(now - m.header.stamp.to_sec())
        stamps[m.seq] = m.header.stamp.to_sec()
        if back is not None:
            back.publish(m)

    def on_vel(m):
        if m.linear.z > 0:
            vel_arrival.setdefault(round((pwm_to_thrust(m.linear.z) - THRUST0) / THRUST_STEP), time.time())

    rospy.Subscriber("cmd_vel", Twist, on_vel, tcp_nodelay=True)
    rospy.Subscriber("cmd_stamped", ControlStamped, on_cmd, tcp_nodelay=True)
    node_stats = {}
    rospy.Subscriber("tunnel/stats", TunnelStats, lambda s: node_stats.update(odometry_sent(s, "out")))
    pub = rospy.Publisher("uav/odometry", Odometry, queue_size=1000)
    m = Odometry()
    m.header.frame_id = "world"
    time.sleep(args.warmup)
    sent = []
    for k, (rate, secs) in enumerate(args.schedule):
        m.child_frame_id = "e%d" % k

        def one(i):
            m.header.stamp = rospy.Time.now()
            pub.publish(m)

        print(json.dumps({"epoch": k, "mark": "start"}), flush=True)
        sent.append(paced(rate, secs, one))
        time.sleep(1.5)   # let the last messages drain (and a tunnel/stats go out) before the count
        print(json.dumps(dict({"epoch": k, "mark": "end"}, **node_stats)), flush=True)
    vel = [vel_arrival[k] - stamps[k] for k in vel_arrival if k in stamps]
    print(json.dumps({"sent": sent, "cmd": summary(lat), "cmd_vel": summary(vel)}), flush=True)


def probe_edge(args):
    """Edge graph: cmd_stamped publisher (30 Hz); odometry latency (epoch 0) and counts per
    epoch; cmd_old round trip."""
    import rospy
    from nav_msgs.msg import Odometry

    from paced5g_msgs.msg import ControlStamped

    rospy.init_node("bench_edge_probe")
    odom_lat, rtt, counts = [], [], {}

    def on_odom(m):
        counts[m.child_frame_id] = counts.get(m.child_frame_id, 0) + 1
        if m.child_frame_id == "e0":
            odom_lat.append(time.time() - m.header.stamp.to_sec())

    rospy.Subscriber("uav/odometry", Odometry, on_odom, tcp_nodelay=True, queue_size=1000)
    rospy.Subscriber("cmd_old", ControlStamped, lambda m: rtt.append(time.time() - m.header.stamp.to_sec()),
                     tcp_nodelay=True)
    pub = rospy.Publisher("cmd_stamped", ControlStamped, queue_size=10)
    c = ControlStamped()
    c.header.frame_id = "world"
    c.thrust = 0.2649
    time.sleep(args.warmup)

    def one(i):
        c.header.stamp = rospy.Time.now()
        c.seq = i + 1
        c.thrust = THRUST0 + THRUST_STEP * c.seq      # lets the onboard probe tell cmd_vel messages apart
        pub.publish(c)

    try:
        if args.commands:
            paced(30.0, args.seconds, one)
        else:
            time.sleep(args.seconds)
        time.sleep(2.0)
    except KeyboardInterrupt:
        pass
    print(json.dumps({"odom": summary(odom_lat), "rtt": summary(rtt), "counts": counts}), flush=True)


class Graphs:
    """Masters, tunnel nodes and probes for one ROS run; everything stopped in close()."""

    def __init__(self, tunnel, tmp, bench_config=None):
        self.procs = []
        self.tunnel_pids = {}
        self.tmp = tmp
        self.uri_o = "http://127.0.0.1:%d" % free_port(socket.SOCK_STREAM)
        self.uri_e = "http://127.0.0.1:%d" % free_port(socket.SOCK_STREAM) if tunnel else self.uri_o
        for uri in sorted({self.uri_o, self.uri_e}):
            self._start(["roscore", "-p", uri.rsplit(":", 1)[1]], uri, quiet=True)
        for uri in sorted({self.uri_o, self.uri_e}):
            self._wait_master(uri)
        if tunnel:
            key = os.path.join(tmp, "bench.key")
            if not os.path.exists(key):
                from paced5g_tunnel import keyfile
                keyfile.write_key_file(key)
            port = self.edge_port = free_port()
            common = ["roslaunch", "--no-summary", "paced5g_tunnel", "tunnel.launch", "key_file:=" + key]
            for role, uri, extra in (("edge", self.uri_e, ["listen:=127.0.0.1:%d" % port]),
                                     ("onboard", self.uri_o, ["peer:=127.0.0.1:%d" % port, "listen:=127.0.0.1:0"])):
                if bench_config:
                    extra = extra + ["config:=" + bench_config[role]]
                p = self._start(common + ["role:=" + role] + extra, uri, quiet=True)
                self.tunnel_pids[role] = p

    def _start(self, cmd, uri, quiet=False, capture=False):
        env = dict(os.environ, ROS_MASTER_URI=uri)
        out = subprocess.PIPE if capture else (subprocess.DEVNULL if quiet else None)
        p = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=out, text=True,
                             stderr=subprocess.DEVNULL if quiet else None)
        self.procs.append(p)
        return p

    @staticmethod
    def _wait_master(uri):
        import rosgraph
        m = rosgraph.Master("/bench", master_uri=uri)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                m.getPid()
                return
            except Exception:
                time.sleep(0.1)
        raise RuntimeError("master %s did not start" % uri)

    def node_pid(self, role):
        """pid of the udp_tunnel process started by this role's roslaunch."""
        parent = self.tunnel_pids[role].pid
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            for d in os.listdir("/proc"):
                if not d.isdigit():
                    continue
                try:
                    with open("/proc/%s/stat" % d) as f:
                        ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                    with open("/proc/%s/cmdline" % d, "rb") as f:
                        cmd = f.read()
                except OSError:
                    continue
                if ppid == parent and b"udp_tunnel" in cmd:
                    return int(d)
            time.sleep(0.2)
        raise RuntimeError("no udp_tunnel process under roslaunch %d" % parent)

    def probe(self, which, *argv):
        return self._start([sys.executable, os.path.abspath(__file__), "--probe", which] + list(argv),
                           self.uri_e if which == "edge" else self.uri_o, capture=True)

    def close(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in reversed(self.procs):
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)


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


def run_ros_latency(seconds, tmp):
    cases = [("bare rospy pair, one master (round trip: the probe republishes)", False, None),
             ("tunnel, two masters (shipped config)", True, None),
             ("tunnel, two masters, edge direct_publish", True, bench_configs(tmp, "direct", direct=True))]
    rows = []
    for name, tunnel, cfgs in cases:
        g = Graphs(tunnel, tmp, cfgs)
        try:
            warm = 4.0
            edge = g.probe("edge", "--seconds", str(seconds), "--warmup", str(warm), "--commands")
            onboard = g.probe("onboard", "--schedule", "100:%g" % seconds, "--warmup", str(warm),
                              *([] if tunnel else ["--loopback"]))
            o = result_of(onboard, seconds + 60)
            e = result_of(edge, seconds + 60)
            rows.append((name, e["odom"], o["cmd"], e["rtt"], o["cmd_vel"]))
        finally:
            g.close()
    print("\n2. ROS publish -> ROS receive, ms  [%.0f s; odometry 100 Hz up + commands 30 Hz down at once]" % seconds)
    print("| path | odometry up p50 | p99 | n | command down (cmd_stamped) p50 | p99 | n "
          "| command -> cmd_vel p50 | p99 | cmd -> cmd_old round trip p50 | p99 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, od, cd, rt, cv in rows:
        print("| %s | %.3f | %.3f | %d | %.3f | %.3f | %d | %s | %s | %.3f | %.3f |" % (
            name, od["p50"], od["p99"], od["n"], cd["p50"], cd["p99"], cd["n"],
            "%.3f" % cv["p50"] if cv["n"] else "-", "%.3f" % cv["p99"] if cv["n"] else "-", rt["p50"], rt["p99"]))
    _, bo, bc, br, _ = rows[0]
    for name, to, tc, tr, tv in rows[1:]:
        print("| **added: %s** | **%.3f** | **%.3f** | | **%.3f** | **%.3f** | | %.3f | %.3f | %.3f | %.3f |" % (
            name.split(", ", 1)[1], to["p50"] - bo["p50"], to["p99"] - bo["p99"], tc["p50"] - bc["p50"],
            tc["p99"] - bc["p99"], tv["p50"] - bc["p50"], tv["p99"] - bc["p99"], tr["p50"] - br["p50"],
            tr["p99"] - br["p99"]))
    print("(command -> cmd_vel has no bare counterpart; its 'added' is against the bare command hop)")
    return rows


# ---------------------------------------------------------------- 3. sustained rate
def core_rate_receiver(key_hex, port, q):
    from paced5g_tunnel import rosio
    from paced5g_tunnel.config import TunnelConfig
    from paced5g_tunnel.endpoint import Endpoint

    counts, cpu = {}, {}

    def handler(t, msg, payload, d):
        e = msg.child_frame_id
        if e not in counts:
            counts[e] = 0
            cpu[e] = [time.process_time(), 0.0]
        counts[e] += 1
        cpu[e][1] = time.process_time()

    cfg = TunnelConfig.from_dict(params("edge", listen="127.0.0.1:%d" % port))
    Endpoint(cfg, bytes.fromhex(key_hex), handler=handler, codecs=rosio.codecs_for(cfg.topics)).start()
    q.put("ready")
    q.get()           # "done"
    q.put({e: (counts[e], (cpu[e][1] - cpu[e][0]) / max(1, counts[e] - 1)) for e in counts})


def run_rate(rates, tmp, secs=3.0):
    import multiprocessing as mp

    from nav_msgs.msg import Odometry

    from paced5g_tunnel import keyfile, rosio
    from paced5g_tunnel.config import TunnelConfig
    from paced5g_tunnel.endpoint import Endpoint

    # core endpoints
    key = keyfile.generate_key().hex()
    port = free_port()
    q = mp.Queue()
    child = mp.Process(target=core_rate_receiver, args=(key, port, q))
    child.start()
    q.get(timeout=30)
    cfg = TunnelConfig.from_dict(params("onboard", listen="127.0.0.1:0", peer="127.0.0.1:%d" % port))
    codecs = rosio.codecs_for(cfg.topics)
    ep = Endpoint(cfg, bytes.fromhex(key), codecs=codecs).start()
    while ep.sessions.current is None:
        time.sleep(0.01)
    m = Odometry()
    m.header.frame_id = "world"
    core = []
    for k, rate in enumerate(rates):
        m.child_frame_id = "e%d" % k
        payload = codecs[ODOM].encode(m)
        c0 = time.process_time()
        n = paced(rate, secs, lambda i, payload=payload: ep.send(ODOM, payload))
        core.append((rate, n, (time.process_time() - c0) / n))
        time.sleep(1.0)
    q.put("done")
    got = q.get(timeout=30)
    child.join(10)
    ep.close()
    # ROS path through both nodes (queue sizes 1000 for the test, queued and direct publishing),
    # and a bare pair for reference
    bare = ros_rate(False, rates, secs, tmp, None)
    queued = ros_rate(True, rates, secs, tmp, bench_configs(tmp, "q1000", 1000))
    direct = ros_rate(True, rates, secs, tmp, bench_configs(tmp, "q1000d", 1000, direct=True))
    print("\n3. Sustained odometry rate, onboard -> edge, without loss? (%.0f s per step; Odometry %d B)"
          % (secs, len(payload)))
    print("| offered [msg/s] | core: received / sent | core CPU/msg: sender | receiver "
          "| ROS bare pair: received / published | ROS tunnel queued: received / published "
          "[sent by onboard node; edge kernel drops] | CPU/msg onboard node | edge node "
          "| ROS tunnel direct_publish: received / published [sent; drops] | CPU/msg onboard node | edge node |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    mark = lambda a, b: "%d / %d%s" % (a, b, "" if a == b else " (loss)")  # noqa: E731
    for k, (rate, n, cpu_s) in enumerate(core):
        rc, rcpu = got.get("e%d" % k, (0, float("nan")))
        cells = []
        for ts, tr, cpu, node_sent, kdrops in (queued[k], direct[k]):
            cells.append("%s [%d; %d] | %.1f us | %.1f us" % (
                mark(tr, ts), node_sent, kdrops, cpu["onboard"] / max(1, tr) * 1e6, cpu["edge"] / max(1, tr) * 1e6))
        print("| %d | %s | %.1f us | %.1f us | %s | %s |" % (
            rate, mark(rc, n), cpu_s * 1e6, rcpu * 1e6, mark(bare[k][1], bare[k][0]), " | ".join(cells)))
    return core, got, bare, queued, direct


def ros_rate(tunnel, rates, secs, tmp, cfgs):
    """[(published, received, {role: node CPU s})] per rate, through the tunnel or a bare pair."""
    g = Graphs(tunnel, tmp, cfgs)
    try:
        warm = 4.0
        schedule = ",".join("%g:%g" % (r, secs) for r in rates)
        edge = g.probe("edge", "--seconds", str(warm + sum(secs + 3.0 for _ in rates)), "--warmup", "0")
        onboard = g.probe("onboard", "--schedule", schedule, "--warmup", str(warm))
        pids = {role: g.node_pid(role) for role in ("edge", "onboard")} if tunnel else {}
        cpu, c0, marks = [], {}, []
        for line in onboard.stdout:          # the probe marks each step: sample the nodes around it
            ev = json.loads(line) if line.startswith("{") else {}
            if ev.get("mark") == "start":
                c0 = {r: cpu_of(p) for r, p in pids.items()}
            elif ev.get("mark") == "end":
                cpu.append({r: cpu_of(p) - c0[r] for r, p in pids.items()})
                ev["kernel_drops"] = kernel_drops(g.edge_port) if tunnel else 0
                marks.append(ev)
            elif "sent" in ev:
                o = ev
                break
        onboard.wait(30)
        os.killpg(edge.pid, signal.SIGINT)   # it has counted everything by now
        e = result_of(edge, 60)
    finally:
        g.close()
    rows = []
    for k in range(len(rates)):
        prev = marks[k - 1] if k else {}
        m = marks[k]
        sent_by_node = m.get("node_messages", 0) - prev.get("node_messages", 0)
        rows.append((o["sent"][k], e["counts"].get("e%d" % k, 0), cpu[k] if tunnel else {"onboard": 0.0, "edge": 0.0},
                     sent_by_node, m["kernel_drops"] - prev.get("kernel_drops", 0)))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--only", choices=["core", "ros", "rate"])
    ap.add_argument("--rates", default="1000,2000,5000,8000,12000")
    ap.add_argument("--probe", choices=["edge", "onboard"], help=argparse.SUPPRESS)
    ap.add_argument("--schedule", default="", help=argparse.SUPPRESS)
    ap.add_argument("--warmup", type=float, default=3.0, help=argparse.SUPPRESS)
    ap.add_argument("--commands", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--loopback", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.probe:
        args.schedule = [tuple(float(x) for x in s.split(":")) for s in args.schedule.split(",") if s]
        return (probe_edge if args.probe == "edge" else probe_onboard)(args)
    print("load average before: %s" % " ".join(open("/proc/loadavg").read().split()[:3]))
    with tempfile.TemporaryDirectory(prefix="p5bench-") as tmp:
        if args.only in (None, "core"):
            run_core(args.seconds)
        if args.only in (None, "ros"):
            run_ros_latency(args.seconds, tmp)
        if args.only in (None, "rate"):
            run_rate([int(r) for r in args.rates.split(",")], tmp)
    print("\nload average after: %s" % " ".join(open("/proc/loadavg").read().split()[:3]))


if __name__ == "__main__":
    sys.exit(main())
