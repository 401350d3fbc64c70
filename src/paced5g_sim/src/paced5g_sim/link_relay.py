"""The link emulator: a UDP relay applying a :class:`paced5g_sim.link.Channel` per direction.

Topology (like a NAT between the drone and the edge):

    onboard tunnel --(dials --listen)--> [relay] --(own socket)--> edge tunnel (--edge)
                   <--(to the onboard's last address)--        <--

Up = onboard -> edge, down = edge -> onboard; each direction has its own independent channel.

Timing: one thread, one heap of departures. Arrival times come from the kernel's receive
timestamps (SO_TIMESTAMPNS) where available, so a datagram that arrives while the relay is busy
is still delayed from the moment it arrived. The loop sleeps in select() until shortly before
the next departure and spins the last ``spin`` seconds, which keeps the departure error well
under a millisecond on an idle core (the kernel's timer slack alone is ~50 us).

Faults at run time (:mod:`paced5g_sim.link_faults`): with ``--control HOST:PORT`` the relay
also reads JSON fault requests there, applies each to its channels from that moment (the
datagrams in flight are re-timed: a stall holds them, an outage drops them) and answers the
sender; the faults applied are listed in the counters (``faults``).

Counters go to ``--stats-file`` as JSON (rewritten every ``stats_period`` s and at exit;
format: {"profile", "seed", "elapsed", "up": {...}, "down": {...}}, per direction the keys of
:meth:`paced5g_sim.link_stats.ChannelStats.as_dict`), and a summary is printed at exit.
"""
import argparse
import heapq
import json
import os
import select
import signal
import socket
import struct
import sys
import threading
import time

from paced5g_sim.link import channels, load_profile
from paced5g_sim.link_faults import parse_fault

SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)   # Linux value; Python does not export it
_TS = struct.Struct("@ll")                                # struct timespec
_ANC = socket.CMSG_SPACE(_TS.size)
MAX_DATAGRAM = 65535


def parse_addr(s):
    host, _, port = s.rpartition(":")
    if not host or not port.isdigit():
        raise argparse.ArgumentTypeError("expected HOST:PORT, got %r" % (s,))
    return host, int(port)


def enable_timestamps(sock):
    """Ask the kernel to stamp each received datagram (SO_TIMESTAMPNS). False if unsupported."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        return True
    except OSError:
        return False


def recv_stamped(sock):
    """(data, address, kernel receive time on the realtime clock or None) of one datagram."""
    data, anc, _, addr = sock.recvmsg(MAX_DATAGRAM, _ANC)
    for level, typ, raw in anc:
        if level == socket.SOL_SOCKET and typ == SO_TIMESTAMPNS and len(raw) >= _TS.size:
            sec, nsec = _TS.unpack(raw[:_TS.size])
            return data, addr, sec + nsec * 1e-9
    return data, addr, None


def set_realtime(priority):
    """SCHED_FIFO at ``priority`` for this process; returns True if granted.

    A user-space netem must wake up on time even when other processes keep the CPUs busy; a
    real-time class does that. The loop blocks in select() between departures and spins at
    most ``spin`` before each, so it cannot starve the machine (and the kernel's RT throttling
    would stop it doing so anyway).
    """
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (OSError, ValueError):
        return False


def write_json_atomic(path, data):
    tmp = "%s.tmp.%d" % (path, os.getpid())
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, path)


class LinkRelay:
    def __init__(self, listen, edge, up, down, spin=0.0003, clock=time.monotonic, control=None):
        """``control``: (host, port) to take fault requests on (None: no control channel)."""
        self.up, self.down = up, down
        self.spin, self.clock = spin, clock
        self.onboard = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.onboard.bind(listen)
        self.edge = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.edge.connect(edge)       # source address from the route; only the edge's datagrams come back
        self.kernel_ts = True
        for s in (self.onboard, self.edge):
            s.setblocking(False)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 21)
            self.kernel_ts = enable_timestamps(s) and self.kernel_ts
        self.peer = None              # the onboard side's last address (NAT-style answer-back)
        self.heap = []
        self._n = 0
        self.t0 = None
        self.recv_errors = 0
        self.realtime = False
        self.faults = []              # the faults applied: their mapping, direction windows [s since t0]
        self.control = None
        if control is not None:
            self.control = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.control.bind(control)
            self.control.setblocking(False)

    @property
    def listen_address(self):
        return self.onboard.getsockname()

    @property
    def edge_side_address(self):
        """Where the edge sees the onboard side's datagrams come from."""
        return self.edge.getsockname()

    @property
    def control_address(self):
        return self.control.getsockname() if self.control is not None else None

    def close(self):
        self.onboard.close()
        self.edge.close()
        if self.control is not None:
            self.control.close()

    # --- faults --------------------------------------------------------------------------------
    def inject(self, fault):
        """Apply a Fault from now on; re-time the datagrams in flight. Returns (start, end) [s since t0]."""
        self.t0 = self.clock() if self.t0 is None else self.t0
        now = self.clock() - self.t0
        window = None
        for direction, ch in (("up", self.up), ("down", self.down)):
            w = ch.inject(fault, now)
            if w is None:
                continue
            window = w
            kept = []
            for due, n, d, seq, t_in, data in self.heap:
                if d == direction:
                    new = ch.retime(due - self.t0)
                    if new is None:
                        continue
                    due = new + self.t0
                kept.append((due, n, d, seq, t_in, data))
            heapq.heapify(kept)
            self.heap = kept
        self.faults.append(dict(fault.to_dict(), start=window[0], end=window[1]))
        return window

    def _control(self):
        """Answer every pending fault request on the control socket."""
        while True:
            try:
                data, addr = self.control.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.recv_errors += 1
                continue
            try:
                start, end = self.inject(parse_fault(data))
                reply = {"ok": True, "id": len(self.faults) - 1, "start": start, "end": end}
            except ValueError as e:
                reply = {"ok": False, "error": str(e)}
            try:
                self.control.sendto(json.dumps(reply).encode("utf-8"), addr)
            except OSError:
                self.recv_errors += 1

    # --- receiving -----------------------------------------------------------------------------
    def _drain(self, sock, channel, direction):
        offset = time.time() - self.clock()     # realtime -> our clock
        while True:
            try:
                data, addr, t_real = recv_stamped(sock)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:                     # e.g. ICMP port unreachable from a not-yet-started edge
                self.recv_errors += 1
                continue
            t = self.clock() if t_real is None else t_real - offset
            if direction == "up":
                self.peer = addr
            for dep, seq in channel.admit(t - self.t0):
                heapq.heappush(self.heap, (dep + self.t0, self._n, direction, seq, t, data))
                self._n += 1

    # --- sending -------------------------------------------------------------------------------
    def _send_due(self):
        heap = self.heap
        while heap and heap[0][0] <= self.clock():
            due, _, direction, seq, t_in, data = heapq.heappop(heap)
            ch = self.up if direction == "up" else self.down
            try:
                if direction == "up":
                    self.edge.send(data)
                elif self.peer is None:
                    ch.stats.c["dropped_no_peer"] += 1
                    continue
                else:
                    self.onboard.sendto(data, self.peer)
            except OSError:
                ch.stats.c["dropped_send_error"] += 1
                continue
            t_out = self.clock()
            ch.delivered(seq, t_in - self.t0, due - self.t0, t_out - self.t0)

    def run(self, should_stop, on_idle=None, idle=0.05):
        """Relay until ``should_stop()``. ``on_idle(now, slack)`` runs every turn of the loop with the
        time to the next departure, so housekeeping can wait for a gap in the traffic."""
        self.t0 = self.clock() if self.t0 is None else self.t0
        socks = [self.onboard, self.edge] + ([self.control] if self.control is not None else [])
        chans = {self.onboard: (self.up, "up"), self.edge: (self.down, "down")}
        while not should_stop():
            self._send_due()
            now = self.clock()
            wait = (self.heap[0][0] - now) if self.heap else idle
            if on_idle is not None and on_idle(now, wait):
                now = self.clock()
                wait = (self.heap[0][0] - now) if self.heap else idle
            timeout = max(0.0, min(wait, idle) - self.spin)
            ready, _, _ = select.select(socks, [], [], timeout)
            for s in ready:
                if s is self.control:
                    self._control()
                else:
                    self._drain(s, *chans[s])
            if self.heap:
                due = self.heap[0][0]
                if due - self.clock() <= self.spin:
                    while self.clock() < due:   # the short final spin
                        pass

    def stats(self, profile_name="", seed=None):
        now = self.clock()
        return {"profile": profile_name, "seed": seed, "elapsed": (now - self.t0) if self.t0 else 0.0,
                "kernel_timestamps": self.kernel_ts, "realtime": self.realtime, "recv_errors": self.recv_errors,
                "peer": "%s:%d" % self.peer if self.peer else "", "faults": list(self.faults),
                "up": self.up.stats.as_dict(), "down": self.down.stats.as_dict()}


def summary(stats):
    """Human-readable counters, one line per direction."""
    lines = ["link %s (seed %s), %.1f s:" % (stats["profile"], stats["seed"], stats["elapsed"])]
    for d in ("up", "down"):
        s = stats[d]
        ms = lambda v: "-" if v is None else "%.2f" % (1e3 * v)  # noqa: E731
        lines.append("  %-4s received %d delivered %d dropped loss %d outage %d other %d duplicated %d "
                     "reordered %d | delay mean %s std %s max %s ms | error p99 %s ms" % (
                         d, s["received"], s["delivered"], s["dropped_loss"], s["dropped_outage"],
                         s["dropped_no_peer"] + s["dropped_send_error"], s["duplicated"], s["reordered"],
                         ms(s["delay_mean"]), ms(s["delay_std"]), ms(s["delay_max"]), ms(s["delivery_error_p99"])))
        if s.get("dropped_fault_outage") or s.get("dropped_fault_loss") or s.get("stalled") or s.get("fault_delayed"):
            lines.append("       faults: dropped outage %d loss %d, stalled %d, delayed %d" % (
                s["dropped_fault_outage"], s["dropped_fault_loss"], s["stalled"], s["fault_delayed"]))
    for f in stats.get("faults") or []:
        lines.append("  fault %s %s from %.2f s to %.2f s" % (f["kind"], f["direction"], f["start"], f["end"]))
    return "\n".join(lines)


def build_parser():
    ap = argparse.ArgumentParser(prog="link_emulator", description="User-space 5G link emulator (UDP relay).")
    ap.add_argument("--profile", default="default", help="name in config/link_profiles or a YAML path")
    ap.add_argument("--listen", type=parse_addr, default=("127.0.0.1", 47100),
                    help="onboard-facing address the onboard tunnel dials (default 127.0.0.1:47100)")
    ap.add_argument("--edge", type=parse_addr, default=("127.0.0.1", 47000),
                    help="the edge tunnel's address (default 127.0.0.1:47000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--stats-file", default="", help="write the counters here as JSON (periodically and at exit)")
    ap.add_argument("--stats-period", type=float, default=1.0, help="seconds between stats-file updates")
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: until signalled)")
    ap.add_argument("--spin", type=float, default=0.0003, help="busy-wait this long before a departure [s]")
    ap.add_argument("--rt-priority", type=int, default=10,
                    help="ask for SCHED_FIFO at this priority so delivery does not wait for a busy CPU "
                         "(0: normal scheduling; silently normal where not permitted)")
    ap.add_argument("--control", type=parse_addr, default=None,
                    help="HOST:PORT to take fault requests on (JSON, paced5g_sim.link_faults; port 0: any)")
    ap.add_argument("--ros-stats", action="store_true",
                    help="also publish paced5g_msgs/LinkStats on link/stats (needs ROS_MASTER_URI)")
    ap.add_argument("--quiet", action="store_true", help="no summary at exit")
    return ap


def main(argv=None, on_stats=None):
    """CLI entry point; ``on_stats(stats_dict)`` is called at each stats period (ROS publishing)."""
    args = build_parser().parse_args(argv)
    try:
        prof = load_profile(args.profile)
        up, down = channels(prof, args.seed)
    except (OSError, ValueError) as e:
        print("link_emulator: %s" % e, file=sys.stderr)
        return 2
    try:
        relay = LinkRelay(args.listen, args.edge, up, down, spin=args.spin, control=args.control)
    except OSError as e:
        print("link_emulator: cannot bind %s:%d%s: %s" % (args.listen + (
            " or the control address %s:%d" % args.control if args.control else "", e)), file=sys.stderr)
        return 2
    relay.realtime = set_realtime(args.rt_priority) if threading.current_thread() is threading.main_thread() else False
    stop = []
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.append(True))
    start = time.monotonic()
    end = start + args.duration if args.duration > 0 else None
    next_stats = [start]

    def report():
        st = relay.stats(prof.name, args.seed)
        if args.stats_file:
            write_json_atomic(args.stats_file, st)
        if on_stats is not None:
            try:
                on_stats(st)
            except Exception as e:  # noqa: BLE001 - publishing stats must never stop the link
                print("link_emulator: stats callback failed: %r" % (e,), file=sys.stderr, flush=True)

    def on_idle(now, slack):
        # write in a gap of > 3 ms between departures, or anyway once a period late
        if now >= next_stats[0] and (slack > 0.003 or now >= next_stats[0] + args.stats_period):
            next_stats[0] = now + args.stats_period
            report()
            return True
        return False

    print("link_emulator: profile %s, listening on %s:%d, edge %s:%d, seed %d%s%s%s" % (
        prof.name, args.listen[0], relay.listen_address[1], args.edge[0], args.edge[1], args.seed,
        ", faults on %s:%d" % relay.control_address if relay.control is not None else "",
        "" if relay.kernel_ts else " (no kernel timestamps)", "" if relay.realtime else " (normal scheduling)"),
        flush=True)
    try:
        relay.run(lambda: bool(stop) or (end is not None and time.monotonic() >= end), on_idle)
    finally:
        report()
        relay.close()
    if not args.quiet:
        print(summary(relay.stats(prof.name, args.seed)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
