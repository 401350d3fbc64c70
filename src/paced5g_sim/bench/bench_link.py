"""Delivery accuracy of the link emulator on loopback at 1,000 datagrams/s.

For each case a real `link_emulator` process relays datagrams from a sender process (the
"onboard" side, stamping time.time() into each payload right before sendto) to a receiver
socket (the "edge") that takes the kernel's receive timestamp. Added latency = receive - send
- configured delay. "direct" is the same measurement without the emulator (the floor of the
method). The emulator's own departure error (actual - scheduled send) comes from its stats file.

Targets (issue 3): 0 ms configured -> added latency p99 < 1 ms; 30 ms constant -> delivery
error p99 < 1 ms.

    python bench/bench_link.py [--seconds 10] [--rate 1000] [--repeat 2]
"""
import argparse
import json
import multiprocessing as mp
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "src"))

from paced5g_sim.link_relay import enable_timestamps, recv_stamped  # noqa: E402

NODE = os.path.join(HERE, "..", "nodes", "link_emulator")
EXTRA = []
PKT = struct.Struct("!Id")   # seq, send time (time.time())


def sender(dest, rate, seconds, go):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    go.wait()
    n = int(rate * seconds)
    t0 = time.monotonic() + 0.05
    pad = b"\0" * 200     # about an odometry message
    for i in range(n):
        due = t0 + i / rate
        while True:
            d = due - time.monotonic()
            if d <= 0:
                break
            time.sleep(d if d > 0.0005 else 0)
        s.sendto(PKT.pack(i, time.time()) + pad, dest)
    s.close()


def percentile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


def proc_cpu(pid):
    with open("/proc/%d/stat" % pid) as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(delay, rate, seconds, relay=True, extra=()):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    enable_timestamps(rx)
    rx.settimeout(1.0)
    proc, stats_path, dest, cpu0 = None, None, rx.getsockname(), None
    tmp = tempfile.mkdtemp(prefix="bench_link_")
    if relay:
        prof = os.path.join(tmp, "p.yaml")
        with open(prof, "w") as f:
            f.write("up: &d\n  delay: {model: constant, value: %r}\ndown: *d\n" % delay)
        probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
        probe.close()
        stats_path = os.path.join(tmp, "stats.json")
        proc = subprocess.Popen([sys.executable, NODE, "--profile", prof, "--listen", "127.0.0.1:%d" % port,
                                 "--edge", "%s:%d" % dest, "--stats-file", stats_path, "--quiet"] + EXTRA + list(extra),
                                stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + 10
        while not os.path.exists(stats_path) and time.monotonic() < deadline:
            time.sleep(0.02)
        dest = ("127.0.0.1", port)
        cpu0 = proc_cpu(proc.pid)
    go = mp.Event()
    sp = mp.Process(target=sender, args=(dest, rate, seconds, go))
    sp.start()
    t_start = time.monotonic()
    go.set()
    n, lat = int(rate * seconds), []
    try:
        while len(lat) < n:
            data, _, t_rx = recv_stamped(rx)
            _, t_tx = PKT.unpack(data[:PKT.size])
            lat.append(t_rx - t_tx - delay)
    except socket.timeout:
        pass
    wall = time.monotonic() - t_start
    sp.join()
    case = ("%g ms%s" % (delay * 1e3, " (normal scheduling)" if extra else "")) if relay else "direct"
    row = {"case": case, "sent": n, "received": len(lat),
           "p50": percentile(lat, 0.5), "p99": percentile(lat, 0.99), "max": max(lat) if lat else float("nan"),
           "min": min(lat) if lat else float("nan")}
    if proc is not None:
        cpu = proc_cpu(proc.pid) - cpu0
        proc.terminate()
        proc.wait(10)
        with open(stats_path) as f:
            up = json.load(f)["up"]
        row.update(err_p50=up["delivery_error_p50"], err_p99=up["delivery_error_p99"],
                   err_max=up["delivery_error_max"], cpu=cpu / wall)
    rx.close()
    return row


def fmt_ms(v):
    return "-" if v is None else "%.3f" % (1e3 * v)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--normal", action="store_true",
                    help="also measure the emulator without SCHED_FIFO (--rt-priority 0), for comparison")
    args = ap.parse_args()
    print("link emulator delivery accuracy, %d datagrams/s for %g s, loopback, load %s" % (
        args.rate, args.seconds, " ".join("%.2f" % x for x in os.getloadavg())))
    print("| run | case | received | added p50 ms | added p99 ms | added max ms | emulator error p50 / p99 / max ms "
          "| emulator CPU | target |")
    print("|---|---|---|---|---|---|---|---|---|")
    ok = True
    for r in range(1, args.repeat + 1):
        cases = [(0.0, False, ()), (0.0, True, ()), (0.030, True, ())]
        if args.normal:
            cases += [(0.0, True, ("--rt-priority", "0")), (0.030, True, ("--rt-priority", "0"))]
        for delay, relay, extra in cases:
            row = measure(delay, args.rate, args.seconds, relay, extra)
            if not relay:
                target = "(method floor)"
            elif extra:
                target = "(comparison only)"
            elif delay == 0.0:
                good = row["p99"] < 1e-3
                target = "added p99 < 1 ms: %s" % ("met" if good else "NOT met")
                ok &= good
            else:
                good = row["err_p99"] is not None and row["err_p99"] < 1e-3 and row["p99"] < 1e-3
                target = "error p99 < 1 ms: %s" % ("met" if good else "NOT met")
                ok &= good
            emu = ("%s / %s / %s" % (fmt_ms(row["err_p50"]), fmt_ms(row["err_p99"]), fmt_ms(row["err_max"]))
                   if relay else "-")
            cpu = "%.0f %%" % (100 * row["cpu"]) if relay else "-"
            print("| %d | %s | %d/%d | %s | %s | %s | %s | %s | %s |" % (
                r, row["case"], row["received"], row["sent"], fmt_ms(row["p50"]), fmt_ms(row["p99"]),
                fmt_ms(row["max"]), emu, cpu, target), flush=True)
    print("load after: %s" % " ".join("%.2f" % x for x in os.getloadavg()))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
