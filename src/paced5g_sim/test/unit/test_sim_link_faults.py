"""Faults injected into a running link (paced5g_sim.link_faults): offline semantics through
Channel.simulate, then the control channel of a relay on real loopback sockets."""
import json
import socket
import threading
import time

import pytest

from paced5g_sim.link import Channel
from paced5g_sim.link_faults import Fault, parse_fault, send_fault
from paced5g_sim.link_relay import LinkRelay, summary

CONST = {"delay": {"model": "constant", "value": 0.03}}
RATE = 100.0   # datagrams/s, like the odometry


def arrivals(t_end=10.0, rate=RATE):
    """Entry times half a period off the grid, so no delay lands exactly on a fault's edge."""
    return [(i + 0.5) / rate for i in range(int(t_end * rate))]


def fault(**kw):
    return Fault.from_dict(kw)


def test_a_delay_step_adds_its_delay_to_what_enters_and_the_queue_drains_in_order():
    ch = Channel(CONST, name="up")
    out = ch.simulate(arrivals(), [(2.0, fault(kind="delay", extra=0.13, duration=3.0))])
    delay = [(t, dep - t) for dep, _, t in out]
    step = [d for t, d in delay if 2.0 <= t < 5.0]
    assert len(step) == 300 and min(step) == pytest.approx(0.16) and max(step) == pytest.approx(0.16)
    assert all(d == pytest.approx(0.03) for t, d in delay if t < 2.0 or t > 5.2)
    # after the step the queue is first in, first out: what enters just after waits behind the last slow one
    last_slow = max(t for t, _ in delay if t < 5.0) + 0.16
    assert [t + d for t, d in delay if 5.0 <= t < 5.1] == pytest.approx([last_slow] * 10)
    seqs = [seq for _, seq, _ in out]
    assert seqs == sorted(seqs) and len(out) == 1000
    assert ch.stats.c["fault_delayed"] == 300 and ch.stats.c["held_in_order"] == 12   # 5.005 .. 5.115 s


def test_a_stall_holds_everything_including_what_is_in_flight_and_releases_a_burst_in_order():
    ch = Channel(CONST, name="down")
    out = ch.simulate(arrivals(), [(2.0, fault(kind="stall", duration=4.0, direction="down"))])
    held = [t for t in arrivals() if 2.0 < t + 0.03 < 6.0]     # due inside the stall: in flight at 2.0, or entered
    assert len(held) == 400 and held[0] < 2.0
    assert not [dep for dep, _, _ in out if 2.0 < dep < 6.0]   # nothing leaves during the stall
    burst = [(seq, t) for dep, seq, t in out if dep == 6.0]
    assert [t for _, t in burst] == held                       # all of it at the end, in the order it entered
    assert [s for s, _ in burst] == sorted(s for s, _ in burst)
    assert len(out) == 1000 and ch.stats.c["stalled"] == 400
    after = [dep - t for dep, _, t in out if t > 6.0]
    assert after and max(after) == pytest.approx(0.03)         # and then the link is itself again


def test_an_outage_from_now_drops_what_enters_and_what_would_leave_meanwhile():
    ch = Channel({"delay": {"model": "constant", "value": 0.1}}, name="up")
    out = ch.simulate(arrivals(5.0), [(2.0, fault(kind="outage", duration=1.0))])
    entered = {t for _, _, t in out}
    lost = [t for t in arrivals(5.0) if t not in entered]
    assert lost == [t for t in arrivals(5.0) if 1.9 < t < 3.0]  # in flight at 2.0 (due before 3.0), and entering
    assert len(lost) == 110 and ch.stats.c["dropped_fault_outage"] == 110
    assert not [dep for dep, _, _ in out if 2.0 <= dep < 3.0]


def test_extra_loss_applies_only_inside_its_window_and_has_its_own_counter():
    ch = Channel(CONST, seed=3, name="up")
    out = ch.simulate(arrivals(20.0), [(5.0, fault(kind="loss", duration=10.0,
                                                   loss={"model": "bernoulli", "p": 0.3}))])
    kept = {t for _, _, t in out}
    assert all(t in kept for t in arrivals(20.0) if not 5.0 <= t < 15.0)
    lost = ch.stats.c["dropped_fault_loss"]
    assert 0.25 * 1000 < lost < 0.35 * 1000 and ch.stats.c["dropped_loss"] == 0
    assert len(out) == 2000 - lost


def test_a_fault_for_one_direction_leaves_the_other_alone_and_after_delays_it():
    up, down = Channel(CONST, name="up"), Channel(CONST, name="down")
    f = fault(kind="outage", duration=1.0, direction="down", after=0.5)
    assert up.inject(f, 1.0) is None and down.inject(f, 1.0) == (1.5, 2.5)
    assert len(up.simulate(arrivals(3.0))) == 300
    got = {round(t, 3) for _, _, t in down.simulate(arrivals(3.0))}
    assert 1.465 in got and 1.475 not in got and 2.495 not in got and 2.505 in got


@pytest.mark.parametrize("bad", [
    {"kind": "jam", "duration": 1.0}, {"kind": "stall"}, {"kind": "stall", "duration": 1, "direction": "sideways"},
    {"kind": "delay", "duration": 1.0}, {"kind": "loss", "duration": 1.0, "loss": {"model": "bernoulli", "p": 2}},
    {"kind": "stall", "duration": 1.0, "colour": "red"}, {"kind": "stall", "duration": -1.0},
])
def test_bad_faults_are_clear_errors(bad):
    with pytest.raises(ValueError, match="link fault"):
        Fault.from_dict(bad)


def test_a_control_datagram_is_one_json_object():
    assert parse_fault(b'{"kind": "delay", "extra": 0.1, "duration": 3}').extra == 0.1
    with pytest.raises(ValueError, match="not JSON"):
        parse_fault(b"stall 4")


class Relay:
    """A LinkRelay with a control socket, in a thread, between two loopback sockets."""

    def __init__(self):
        self.edge = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.edge.bind(("127.0.0.1", 0))
        self.edge.settimeout(3.0)
        self.onboard = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.relay = LinkRelay(("127.0.0.1", 0), self.edge.getsockname(), Channel(CONST, name="up"),
                               Channel(CONST, name="down"), control=("127.0.0.1", 0))
        self.stop = threading.Event()
        self.th = threading.Thread(target=self.relay.run, args=(self.stop.is_set,), daemon=True)

    def __enter__(self):
        self.th.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.th.join(5.0)
        self.relay.close()
        self.edge.close()
        self.onboard.close()


def test_the_control_socket_stalls_a_real_link_and_the_queue_bursts_out_in_order():
    with Relay() as r:
        reply = send_fault(r.relay.control_address, {"kind": "stall", "duration": 0.4, "direction": "up"})
        assert reply["ok"] and reply["end"] - reply["start"] == pytest.approx(0.4)
        t_sent = time.monotonic()
        for i in range(20):
            r.onboard.sendto(b"%02d" % i, r.relay.listen_address)
        got = []
        while len(got) < 20:
            got.append((r.edge.recv(100), time.monotonic()))
        assert [d for d, _ in got] == [b"%02d" % i for i in range(20)]
        assert got[0][1] - t_sent >= 0.35                 # held until the stall's end ...
        assert got[-1][1] - got[0][1] < 0.05              # ... then all at once
        with pytest.raises(ValueError, match="kind"):
            send_fault(r.relay.control_address, {"kind": "jam", "duration": 1.0})
    st = r.relay.stats("t")
    assert st["up"]["stalled"] == 20 and st["down"]["stalled"] == 0
    assert [f["kind"] for f in st["faults"]] == ["stall"]
    assert "fault stall up" in summary(st) and "stalled 20" in summary(st)
    json.dumps(st)   # the stats file stays JSON


def test_no_answer_is_a_timeout():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))      # bound, silent
    with pytest.raises(TimeoutError):
        send_fault(s.getsockname(), {"kind": "stall", "duration": 1.0}, timeout=0.2)
    s.close()
