"""The link emulator relaying real UDP datagrams on loopback, both directions, NAT-style."""
import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time

import pytest

from paced5g_sim.link import Channel
from paced5g_sim.link_relay import LinkRelay, enable_timestamps, main, recv_stamped

LOOP = "127.0.0.1"
NODE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "nodes", "link_emulator")


def udp(timeout=2.0):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOP, 0))
    s.settimeout(timeout)
    enable_timestamps(s)
    return s


class Running:
    """A LinkRelay in a thread, with an 'edge' socket and an 'onboard' socket around it."""

    def __init__(self, up_cfg, down_cfg=None, seed=1):
        self.edge = udp()
        self.onboard = udp()
        self.relay = LinkRelay((LOOP, 0), self.edge.getsockname(), Channel(up_cfg, seed, "up"),
                               Channel(down_cfg if down_cfg is not None else up_cfg, seed, "down"))
        self.stop = threading.Event()
        self.th = threading.Thread(target=self.relay.run, args=(self.stop.is_set,), daemon=True)
        self.th.start()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(5.0)
        assert not self.th.is_alive()
        self.relay.close()
        self.edge.close()
        self.onboard.close()


def recv_all(sock, n, deadline=3.0):
    """[(kernel receive time (time.time() clock), data, address)] of up to n datagrams."""
    out, end = [], time.monotonic() + deadline
    while len(out) < n and time.monotonic() < end:
        try:
            data, addr, t = recv_stamped(sock)
        except socket.timeout:
            break
        out.append((t, data, addr))
    return out


def test_relays_both_ways_and_answers_the_onboard_side_like_a_nat():
    with Running({"delay": {"model": "constant", "value": 0.0}}) as r:
        for i in range(50):
            r.onboard.sendto(b"up%03d" % i, r.relay.listen_address)
        got = recv_all(r.edge, 50)
        assert [d for _, d, _ in got] == [b"up%03d" % i for i in range(50)]
        src = got[0][2]
        assert src == r.relay.edge_side_address       # the edge sees the relay, not the drone
        for i in range(20):
            r.edge.sendto(b"down%02d" % i, src)           # the edge answers whoever wrote to it
        back = recv_all(r.onboard, 20)
        assert [d for _, d, _ in back] == [b"down%02d" % i for i in range(20)]
        assert all(a == r.relay.listen_address for _, _, a in back)
        me = "%s:%d" % r.onboard.getsockname()
    st = r.relay.stats("t")    # after the relay thread ended: its counters are final
    assert (st["up"]["received"], st["up"]["delivered"], st["down"]["delivered"]) == (50, 50, 20)
    assert st["peer"] == me


def test_a_constant_delay_is_applied_never_early():
    with Running({"delay": {"model": "constant", "value": 0.03}}) as r:
        sent = []
        for i in range(40):
            sent.append(time.time())
            r.onboard.sendto(struct.pack("!I", i), r.relay.listen_address)
            time.sleep(0.005)
        got = recv_all(r.edge, 40)
    st = r.relay.stats()["up"]
    assert len(got) == 40
    lat = [t - sent[struct.unpack("!I", d)[0]] for t, d, _ in got]
    assert min(lat) >= 0.0299
    assert sorted(lat)[20] < 0.035                       # median: loose, the machine is shared
    assert st["scheduled_delay_mean"] == pytest.approx(0.03)
    assert 0.0 <= st["delivery_error_mean"] < 0.003 and st["delay_min"] >= 0.03


def test_losses_seen_by_the_edge_are_the_ones_counted():
    with Running({"loss": {"model": "bernoulli", "p": 0.3}}, seed=9) as r:
        r.edge.settimeout(0.3)     # the count is unknown: stop after a quiet 0.3 s
        for i in range(300):
            r.onboard.sendto(b"%d" % i, r.relay.listen_address)
            if i % 50 == 0:
                time.sleep(0.01)
        got = recv_all(r.edge, 300, deadline=1.0)
    st = r.relay.stats()["up"]
    assert st["received"] == 300 and len(got) == st["delivered"] == 300 - st["dropped_loss"]
    assert 50 < st["dropped_loss"] < 130


def test_down_before_any_onboard_datagram_is_a_counted_drop():
    with Running({}) as r:
        r.edge.sendto(b"early", r.relay.edge_side_address)
        deadline = time.monotonic() + 2.0
        while r.relay.down.stats.c["dropped_no_peer"] == 0 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert r.relay.down.stats.c["dropped_no_peer"] == 1


def test_cli_writes_its_counters_and_prints_a_summary(tmp_path, capsys):
    edge = udp()
    stats = tmp_path / "link.json"
    port = udp().getsockname()[1]   # a free port (closed when garbage-collected; fine on loopback)
    th = threading.Thread(target=main, args=(["--profile", "ideal", "--listen", "%s:%d" % (LOOP, port), "--edge",
                                              "%s:%d" % edge.getsockname(), "--stats-file", str(stats),
                                              "--duration", "1.0", "--stats-period", "0.2", "--seed", "4"],))
    th.start()
    cli = udp()
    deadline = time.monotonic() + 2.0
    while not stats.exists() and time.monotonic() < deadline:   # the first write means it is up
        time.sleep(0.01)
    for _ in range(10):
        cli.sendto(b"x", (LOOP, port))
    assert len(recv_all(edge, 10)) == 10
    th.join(5.0)
    assert not th.is_alive()
    st = json.loads(stats.read_text())
    assert st["profile"] == "ideal" and st["seed"] == 4 and st["up"]["delivered"] == 10
    assert st["down"]["received"] == 0 and len(st["up"]["histogram_counts"]) == 150
    assert "up   received 10 delivered 10" in capsys.readouterr().out
    edge.close()
    cli.close()


def test_cli_rejects_a_bad_profile_clearly(capsys):
    assert main(["--profile", "no_such_profile"]) == 2
    assert "no_such_profile" in capsys.readouterr().err


def test_the_node_runs_without_a_master_and_stops_on_sigterm(tmp_path):
    stats = tmp_path / "s.json"
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:1")   # nothing there: must not matter
    p = subprocess.Popen([sys.executable, NODE, "--profile", "default", "--listen", "127.0.0.1:0",
                          "--edge", "127.0.0.1:9", "--stats-file", str(stats)], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 10.0
        while not stats.exists() and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.02)
        assert stats.exists(), p.stderr.read() if p.poll() is not None else "no stats file"
        p.terminate()
        out, err = p.communicate(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, err
    assert "link default (seed 1)" in out
