"""Part 4 (``--flood``): legitimate traffic while forged datagrams flood one end (issue #13).

Three kinds of process per row, all on loopback, through the library Endpoint API (no ROS
graph): the edge endpoint (commands down at 30 Hz, records odometry), the onboard endpoint
(odometry up at 100 Hz, records commands) and a flood generator that sends forged datagrams
at a fixed rate to one end's port: well-formed headers (magic, version, the direction's flag,
a data topic, one fragment), a random session id, sequence number and body of the size of a
real odometry datagram, drawn from a pool of 4096, so each one is new to the receiver and
none can authenticate ("random session"); or the same with the live data session of the
flooded end's peer, read from the legitimate datagrams (an on-path attacker sees it in the clear
header), so each passes the session check and costs the receiver an AEAD open ("live session").
The generator paces itself per millisecond on a connected socket
(socket.send in a tight loop) and reports the rate it actually reached.

Every process gets the same window [t0, t1] on CLOCK_MONOTONIC (shared by the processes):
legitimate messages carry their send time in header.stamp; the receivers keep the latency of
those sent in the window and the arrival times of commands, so a row needs no messages between
the processes while it runs. A message sent in the window and not received by t1 + 1 s is lost.
"""
import multiprocessing as mp
import os
import socket
import struct
import threading
import time

from tunnelbench.common import CMD, ODOM, free_port, kernel_drops, params, pct

RATES = (0, 10000, 30000, 100000)
ODOM_HZ, CMD_HZ = 100.0, 30.0
_STAMP = struct.Struct("<II")
POOL = 4096


def stamp_ns(payload):
    """header.stamp [ns] of a serialized stamped message: bytes 4..12 (after the uint32 seq)."""
    secs, nsecs = _STAMP.unpack_from(payload, 4)
    return secs * 1000000000 + nsecs


class _Capture:
    """The endpoint's socket, remembering the session of the data datagrams sent through it."""

    def __init__(self, sock):
        self._sock = sock
        self.session = None

    def sendto(self, data, addr):
        from paced5g_tunnel import wire

        if len(data) > 4 and not data[3] & wire.FLAG_CONTROL:
            self.session = wire.unpack_header(data).session
        return self._sock.sendto(data, addr)

    def __getattr__(self, name):
        return getattr(self._sock, name)


def legit_side(role, key_hex, edge_port, t0, t1, out_q, ready_q, session_q=None, priority=0):
    """One endpoint: sends its flow from start to ``t1``, records what it receives; with
    ``session_q``, puts its live data session there half a second before ``t0``; ``priority``
    > 0: the edge's receive thread in SCHED_FIFO, as the node runs it (``realtime``)."""
    from nav_msgs.msg import Odometry

    from paced5g_msgs.msg import ControlStamped
    from paced5g_tunnel import rosio
    from paced5g_tunnel.config import TunnelConfig
    from paced5g_tunnel.endpoint import Endpoint

    edge = role == "edge"
    cfg = TunnelConfig.from_dict(params(role, listen="127.0.0.1:%d" % (edge_port if edge else 0),
                                        peer="127.0.0.1:%d" % edge_port))
    lat, arrivals, heard = [], [], threading.Event()

    def handler(topic, obj, payload, delivery):
        if topic.id != (ODOM if edge else CMD):
            return
        now = time.monotonic_ns()
        sent = stamp_ns(payload)
        heard.set()
        if t0 * 1e9 <= sent <= t1 * 1e9:
            lat.append((now - sent) * 1e-9)
            arrivals.append(now * 1e-9)

    ep = Endpoint(cfg, bytes.fromhex(key_hex), handler=handler, codecs=rosio.codecs_for(cfg.topics))
    if session_q is not None:
        ep.sock = capture = _Capture(ep.sock)
    if edge and priority > 0:
        from paced5g_msgs import realtime

        def receive():
            realtime.promote(priority, print)
            ep.run()

        ep._thread = threading.Thread(target=receive, daemon=True)   # joined by ep.close()
        ep._thread.start()
    else:
        ep.start()
    ready_q.put((role, ep.address[1]))
    msg = Odometry() if not edge else ControlStamped()
    msg.header.frame_id = "world"
    codec = rosio.GenpyCodec(type(msg))
    rate, tid = (CMD_HZ, CMD) if edge else (ODOM_HZ, ODOM)
    sent_in_window, k = 0, 0
    start = time.monotonic()
    while True:                      # paced by absolute times: no drift, no catching up in bursts
        t = start + k / rate
        if t > t1:
            break
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.monotonic_ns()
        msg.header.seq = k
        msg.header.stamp.secs, msg.header.stamp.nsecs = divmod(now, 10 ** 9)
        ep.send(tid, codec.encode(msg))
        sent_in_window += t0 * 1e9 <= now <= t1 * 1e9
        k += 1
        if session_q is not None and time.monotonic() > t0 - 0.5:
            session_q.put(capture.session)
            session_q = None
    time.sleep(max(0.0, t1 + 1.0 - time.monotonic()))
    ep.close()
    snap = ep.snapshot()
    drops = dict(zip(snap["drop_reasons"], snap["drop_counts"]))
    for t in snap["topics"]:
        for reason, n in zip(t["drop_reasons"], t["drop_counts"]):
            drops[reason] = drops.get(reason, 0) + n
    out_q.put((role, {"lat": lat, "arrivals": arrivals, "sent": sent_in_window, "heard": heard.is_set(),
                      "drops": drops}))


def forged_pool(to_edge, size, session=None, n=POOL):
    """``n`` forged datagrams of ``size`` bytes for the edge (UP flag, odometry topic) or the
    drone, with random session ids or ``session``."""
    from paced5g_tunnel import wire

    flags, topic = (wire.FLAG_UP, ODOM) if to_edge else (0, CMD)
    out = []
    for _ in range(n):
        sid, seq = struct.unpack(">QQ", os.urandom(16))
        hdr = wire.pack_header(flags, topic, 0, 1, session or sid | 1, seq % (1 << 40) + 1, time.time_ns())
        out.append(hdr + os.urandom(max(0, size - len(hdr))))
    return out


def flood(port, rate, to_edge, size, t0, t1, out_q, session_q=None):
    """Send forged datagrams at ``rate``/s to 127.0.0.1:port from t0 to t1; report what went out.
    ``session_q``: the live session to forge comes from there (None there: random ones)."""
    session = session_q.get(timeout=max(1.0, t0 - time.monotonic() + 5.0)) if session_q is not None else None
    pool = forged_pool(to_edge, size, session)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.connect(("127.0.0.1", port))
    mask = len(pool) - 1
    sent = errors = 0
    time.sleep(max(0.0, t0 - time.monotonic()))
    start = time.monotonic()
    while True:
        now = time.monotonic()
        if now >= t1:
            break
        due = int((now - start) * rate)
        while sent + errors < due:
            try:
                s.send(pool[(sent + errors) & mask])
                sent += 1
            except OSError:          # ICMP refusals, buffer full: counted, never waited on
                errors += 1
        time.sleep(0.0005)
    s.close()
    out_q.put(("flood", {"sent": sent, "errors": errors, "rate": sent / max(1e-9, time.monotonic() - start)}))


def bystander(t0, t1, out_q, period=0.001):
    """A normal-priority thread that sleeps ``period`` in a loop: how late it wakes [s] tells
    what the flooded endpoint leaves to the rest of the machine."""
    late = []
    time.sleep(max(0.0, t0 - time.monotonic()))
    while True:
        due = time.monotonic() + period
        if due > t1:
            break
        time.sleep(period)
        late.append(time.monotonic() - due)
    out_q.put(("bystander", {"p99": pct(late, 0.99), "max": max(late, default=float("nan"))}))


def gaps(arrivals, t0, t1):
    """Largest gap between commands in [t0, t1], the window's edges included [s]."""
    ts = [t0] + sorted(arrivals) + [t1]
    return max(b - a for a, b in zip(ts, ts[1:]))


def run_row(target, rate, seconds, warm=2.0, size=None, live=False, priority=0):
    """One row: ``target`` 'edge' | 'onboard' (who is flooded) at ``rate`` forged datagrams/s,
    with random sessions or (``live``) the session of the flooded end's peer."""
    from paced5g_tunnel import keyfile

    ctx = mp.get_context("fork")
    key = keyfile.generate_key().hex()
    port = free_port()
    out_q, ready_q = ctx.Queue(), ctx.Queue()
    t_start = time.monotonic() + 1.0           # the endpoints' imports and handshake fit in 1 s
    t0 = t_start + warm
    t1 = t0 + seconds
    session_q = ctx.Queue() if live and rate > 0 else None
    peer_of_target = "onboard" if target == "edge" else "edge"
    procs = [ctx.Process(target=legit_side, args=(role, key, port, t0, t1, out_q, ready_q,
                                                  session_q if role == peer_of_target else None, priority))
             for role in ("edge", "onboard")]
    for p in procs:
        p.start()
    ports = dict(ready_q.get(timeout=30) for _ in procs)
    flood_port = ports["edge"] if target == "edge" else ports["onboard"]
    drops0 = kernel_drops(flood_port)
    if rate > 0:
        size = size or 700 + 50    # an Odometry datagram: 700 B payload + header and tag
        fp = ctx.Process(target=flood, args=(flood_port, rate, target == "edge", size, t0, t1, out_q, session_q))
        fp.start()
        procs.append(fp)
    by = ctx.Process(target=bystander, args=(t0, t1, out_q))
    by.start()
    procs.append(by)
    time.sleep(max(0.0, t1 - time.monotonic()))
    kdrops = kernel_drops(flood_port) - drops0     # now: the socket closes after t1 + 1 s
    got = dict(out_q.get(timeout=warm + 60) for _ in procs)
    for p in procs:
        p.join(10)
    e, o = got["edge"], got["onboard"]
    return {
        "target": target, "kind": "live session" if live else "random session", "rate": rate, "achieved": got.get("flood", {}).get("rate", 0.0),
        "odom_n": len(e["lat"]), "odom_sent": o["sent"], "odom_p50": pct(e["lat"], 0.5) * 1e3,
        "odom_p99": pct(e["lat"], 0.99) * 1e3, "odom_max": max(e["lat"], default=float("nan")) * 1e3,
        "cmd_n": len(o["lat"]), "cmd_sent": e["sent"], "cmd_p99": pct(o["lat"], 0.99) * 1e3,
        "cmd_max": max(o["lat"], default=float("nan")) * 1e3, "cmd_gap": gaps(o["arrivals"], t0, t1) * 1e3,
        "kernel_drops": kdrops, "handshake": e["heard"] and o["heard"],
        "drops": got[target]["drops"], "bystander_p99": got["bystander"]["p99"] * 1e3,
        "bystander_max": got["bystander"]["max"] * 1e3, "priority": priority,
    }


def top_drops(drops, n=3):
    return ", ".join("%s %d" % kv for kv in sorted(drops.items(), key=lambda kv: -kv[1])[:n]) or "-"


def verdict(row):
    """The issue's targets for the row's rate: (text, met)."""
    if row["rate"] >= 100000:
        met = max(row["odom_max"], row["cmd_max"]) <= 50.0 and row["cmd_gap"] <= 250.0
        return "max queued <= 50 ms, cmd gap <= 250 ms", met
    if row["rate"] >= 30000:
        met = max(row["odom_p99"], row["cmd_p99"]) <= 5.0 and row["cmd_gap"] <= 100.0
        return "p99 <= 5 ms, cmd gap <= 100 ms", met
    return "-", True


def run_flood(seconds, rates=RATES, targets=("edge", "onboard"), kinds=("random",), priority=0):
    rows = [run_row("edge", 0, seconds, priority=priority)]
    rows += [run_row(t, r, seconds, live=k == "live", priority=priority)
             for k in kinds for t in targets for r in rates if r > 0]
    from paced5g_tunnel import endpoint
    print("\n4. Forged datagrams flooding one end, loopback, library endpoints (%s)  [%.0f s per row; "
          "odometry 100 Hz up, commands 30 Hz down; edge receive thread %s]" % (
              os.path.relpath(endpoint.__file__), seconds,
              "SCHED_FIFO %d" % priority if priority else "at normal priority"))
    print("| flooded end | forgeries | forged/s asked | achieved | odometry p50 ms | p99 | max | received / sent "
          "| command p99 ms | max | largest command gap at the drone ms | received / sent "
          "| kernel drops at the flooded port | its endpoint's drops "
          "| 1 kHz sleeper at normal priority: late p99 / max ms | target | met |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        text, met = verdict(r)
        print("| %s | %s | %d | %.0f | %.2f | %.2f | %.1f | %d / %d | %.2f | %.1f | %.1f | %d / %d | %d | %s | %.1f / %.1f | %s | %s |" % (
            r["target"] if r["rate"] else "none", r["kind"] if r["rate"] else "-", r["rate"], r["achieved"], r["odom_p50"], r["odom_p99"],
            r["odom_max"], r["odom_n"], r["odom_sent"], r["cmd_p99"], r["cmd_max"], r["cmd_gap"], r["cmd_n"],
            r["cmd_sent"], r["kernel_drops"], top_drops(r["drops"]) if r["rate"] else "-",
            r["bystander_p99"], r["bystander_max"], text, ("yes" if met else "**NO**") if text != "-" else "-"))
    return rows
