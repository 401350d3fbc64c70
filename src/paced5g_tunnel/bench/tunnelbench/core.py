"""Part 1 and the core half of part 3: two Endpoints in two processes, no ROS graph.

Latency = receive callback - send call (CLOCK_MONOTONIC, shared by the processes), against raw
sockets carrying the same bytes the same way; the sustained rate counts what one endpoint
receives of what the other sends, with the CPU time per message of each side.
"""
import multiprocessing as mp
import select
import socket
import struct
import threading
import time

from tunnelbench.common import CMD, ODOM, Messages, free_port, paced, params, summary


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


def core_rate_receiver(key_hex, port, q, check_only=False):
    """The edge side of core_rate; ``check_only``: the node's edge codecs (layout check, no genpy
    decode); steps told apart by child_frame_id "e<k>", read from its bytes (k < 10)."""
    from paced5g_tunnel import rosio
    from paced5g_tunnel.config import TunnelConfig
    from paced5g_tunnel.endpoint import Endpoint

    counts, cpu = {}, {}

    def handler(t, msg, payload, d):
        e = "e%d" % (payload[16 + 5 + 4 + 1] - 48) if check_only else msg.child_frame_id
        if e not in counts:
            counts[e] = 0
            cpu[e] = [time.process_time(), 0.0]
        counts[e] += 1
        cpu[e][1] = time.process_time()

    cfg = TunnelConfig.from_dict(params("edge", listen="127.0.0.1:%d" % port))
    codecs = rosio.codecs_for(cfg.topics)
    if check_only:
        codecs = {tid: c.checker() for tid, c in codecs.items()}
    Endpoint(cfg, bytes.fromhex(key_hex), handler=handler, codecs=codecs).start()
    q.put("ready")
    q.get()           # "done"
    q.put({e: (counts[e], (cpu[e][1] - cpu[e][0]) / max(1, counts[e] - 1)) for e in counts})


def core_rate(rates, secs, check_only=False):
    """Odometry at each rate from an onboard Endpoint to an edge one in a child process.

    Returns ([(rate, sent, sender CPU s/msg)], {step: (received, receiver CPU s/msg)}, Odometry bytes).
    """
    from nav_msgs.msg import Odometry

    from paced5g_tunnel import keyfile, rosio
    from paced5g_tunnel.config import TunnelConfig
    from paced5g_tunnel.endpoint import Endpoint

    key = keyfile.generate_key().hex()
    port = free_port()
    q = mp.Queue()
    child = mp.Process(target=core_rate_receiver, args=(key, port, q, check_only))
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
    return core, got, len(payload)
