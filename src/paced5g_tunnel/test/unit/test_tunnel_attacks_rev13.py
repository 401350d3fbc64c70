"""The review of the issue #13 hardening (REV13), one test per finding, on real loopback sockets
with one simulated clock (tunnel_syncworld). Each failed on the code the review attacked.

- H1: ping answers held along with the commands moved the clock estimate: 3 s old commands flew
  with no failsafe;
- H2: a re-pairing retired the old peer instance: a response relayed from a second live edge
  holding the key (or across pairs sharing one key) took the link away for good;
- M1: forgeries copying the pairing's clear-text ids were never shed;
- M2: recorded pings replayed from the drone's own address kept a restarted drone from pairing;
- L1: a backward step of the edge clock by 0.2 s or more left every command refused until the
  next scheduled ping, a gap the failsafe took.
"""
import os
import struct

import pytest
from tunnel_syncworld import EDGE_CLOCK_OFFSET, attacker_socket, is_data, received

from paced5g_tunnel import wire
from paced5g_tunnel.endpoint import _DEFER_MAX, _URGENT_CONTROL, _URGENT_FAILS
from paced5g_tunnel.onboard import FAILSAFE, CommandArbiter

CMD, ODOM = 1, 2
_CMD = struct.Struct(">Qdd")    # seq, stamp (edge wall clock), true send time (the simulation's)


class Flight:
    """The edge commanding at 30 Hz, the drone's arbiter flying what its tunnel delivers."""

    def __init__(self, make_world, **kw):
        self.arbiter = CommandArbiter(unlock_rate=0.0)
        self.delivered, self.flown, self.modes = [], [], []   # (receipt, true age); (time, mode)
        self.w = make_world(onboard_handler=self.on_command, **kw)
        self.seq = 0

    def on_command(self, topic, obj, payload, delivery):
        seq, stamp, sent = _CMD.unpack(payload)
        now = self.w.clock.t
        self.delivered.append((now, now - sent))
        if self.arbiter.on_command(0.265, 0.0, 0.0, 0.0, now, seq=seq, stamp=stamp, onboard_clock=now) is None:
            return False
        self.flown.append((now, now - sent))
        return True

    def fly(self, seconds, dt=0.01):
        w = self.w
        t_end, next_cmd = w.clock.t + seconds, w.clock.t
        while w.clock.t < t_end:
            if w.clock.t >= next_cmd:
                self.seq += 1
                w.edge.send(CMD, _CMD.pack(self.seq, w.edge.wall_ns() * 1e-9, w.clock.t))
                next_cmd += 1 / 30.0
            w.advance(dt)
            self.arbiter.tick(w.clock.t)
            self.modes.append((w.clock.t, self.arbiter.mode))

    def engaged(self):
        return [t for t, m in self.modes if m == FAILSAFE]


def longest_gap(times):
    return max(b - a for a, b in zip(times, times[1:]))


# ---------------------------------------------------------------------------------------- H1
def test_commands_held_3_s_with_the_ping_answers_held_6_s_hand_the_drone_to_its_failsafe(worlds):
    """The review's longest row: the downlink's commands held 0.025 s more per second up to 3 s,
    the edge's control records (ping answers) twice as long, for 150 s. Before: 3.02 s old commands
    flown, 600 of them in the last 20 s, the failsafe never engaged. The offset's interval cannot
    be moved by delays, so no command older than max_transit (0.5 s) flies: the failsafe takes over
    once the delay passes it, 20 s in, and keeps the drone."""
    f = Flight(worlds)
    w = f.w
    assert w.run_until(w.paired, 2.0) is not None
    t0 = w.clock.t

    def hold(d, direction, now):
        if direction != "down":
            return None
        delay = min(3.0, 0.025 * (now - t0))
        return now + (2.0 * delay if not is_data(d) else delay)

    w.relay.hold = hold
    f.fly(150.0, dt=1 / 30.0)                                     # one step per command: 4500 steps
    oldest = max(age for _, age in f.flown)
    engaged = [t - t0 for t in f.engaged()]
    late = [age for t, age in f.flown if t - t0 > 130.0]
    drops = w.onboard.stats.topics[CMD].drops
    print("H1 3 s / 6 s: %d flown, oldest %.3f s, failsafe from %s s, too_old %d, flown in the last 20 s %d"
          % (len(f.flown), oldest, "%.2f" % engaged[0] if engaged else "never", drops["too_old"], len(late)))
    # no command older than max_transit flies; the failsafe takes over 0.25 s after the last one,
    # once the delay plus the relay's steps (up to two of 33 ms: ages arrive in multiples) passes it
    assert oldest <= 0.5 + 1e-6
    # (while the delay crosses it, the steps let some through: the failsafe may hand back briefly)
    assert engaged and 17.3 + 0.25 - 0.05 <= engaged[0] <= 20.0 + 0.25 + 0.07
    assert all(m == FAILSAFE for t, m in f.modes if t - t0 > 20.0 + 0.25 + 0.07)
    assert late == [] and drops["too_old"] > 3000


# ---------------------------------------------------------------------------------------- H2
def relay_handshake(attacker, ping, edge_addr, drone, settle):
    """The attacker sends a live ping of the drone to another edge and relays what it answers."""
    attacker.sendto(ping, edge_addr)
    settle()
    answers = [d for d, _ in received(attacker)]
    for d in answers:
        attacker.sendto(d, drone.address)
    settle()
    return answers


def last_ping(datagrams):
    return [d for d in datagrams if not is_data(d)][-1]


def traffic(w, seconds, dt=0.1):
    """Commands and odometry every ``dt``; returns how many of each arrived."""
    n_cmd, n_odom = len(w.got_onboard.items), len(w.got_edge.items)
    for i in range(int(round(seconds / dt))):
        w.edge.send(CMD, b"c%d" % i)
        w.onboard.send(ODOM, b"o%d" % i)
        w.advance(dt)
    return len(w.got_onboard.items) - n_cmd, len(w.got_edge.items) - n_odom


def test_a_response_relayed_from_a_second_live_edge_does_not_take_the_link(worlds, key):
    """Review H2 (second_edge_relay.py): before, the drone paired with edge #2, retired its real
    edge's instance and got 0 commands in the next 30 s (344 old_session drops, 5 rebinds)."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    edge2 = w.make_edge(key)
    w.extra.append(edge2)
    attacker = attacker_socket(w)
    assert traffic(w, 0.5) == (5, 5)
    answers = relay_handshake(attacker, last_ping(w.relay.up), edge2.address, w.onboard, w.settle)
    assert len(answers) == 1                                       # edge #2 did respond
    assert w.onboard.sessions.current.peer == w.edge.instance      # ignored: our edge answers
    assert traffic(w, 30.0) == (300, 300)
    assert w.onboard.stats.rebinds == 0 and w.onboard.stats.drops["old_session"] == 0


def test_a_drone_paired_away_while_its_edge_was_silent_comes_back(worlds, key):
    """Same, but the real edge is silent (black-holed both ways) for 1.5 s, so the drone takes edge
    #2's relayed response. Edge #2 never hears from the drone again (it sends to its configured
    peer only); once the path is back, the real edge pairs again. Before: never."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    edge2 = w.make_edge(key)
    w.extra.append(edge2)
    attacker = attacker_socket(w)
    w.relay.hold = lambda d, direction, now: now + 1e6          # black hole
    w.run_until(lambda: False, 1.5)
    relay_handshake(attacker, last_ping(w.relay.up), edge2.address, w.onboard, w.settle)
    assert w.onboard.sessions.current.peer == edge2.instance
    w.relay.held.clear()
    w.relay.hold = lambda d, direction, now: None
    took = w.run_until(lambda: w.paired() and w.onboard.sessions.current.peer == w.edge.instance
                       and w.edge.sessions.current.peer == w.onboard.instance
                       and w.edge.sessions.current.theirs == w.onboard.sessions.current.ours, 5.0)
    print("H2 paired away and back: the real edge again after %s s" % took)
    assert took is not None and took < 2.5
    assert traffic(w, 10.0) == (100, 100)


def two_pairs_one_key(worlds, links=None):
    named = [{"link": name} for name in links] if links else [{}, {}]
    a = worlds(edge=named[0], onboard=named[0])
    b = worlds(clock=a.clock, edge=named[1], onboard=named[1])
    for w in (a, b):
        assert w.run_until(lambda w=w: w.paired(), 2.0) is not None

    def settle():
        a.settle()
        b.settle()
    return a, b, settle


def fleet_traffic(a, b, seconds, dt=0.1):
    counts = [0, 0, 0, 0]
    base = [len(a.got_onboard.items), len(a.got_edge.items), len(b.got_onboard.items), len(b.got_edge.items)]
    for _ in range(int(round(seconds / dt))):
        for w in (a, b):
            w.edge.send(CMD, b"c")
            w.onboard.send(ODOM, b"o")
        a.advance(dt)
        b.advance(0.0)
    now = [len(a.got_onboard.items), len(a.got_edge.items), len(b.got_onboard.items), len(b.got_edge.items)]
    for i in range(4):
        counts[i] = now[i] - base[i]
    return tuple(counts)


def cross_relay(a, b, settle):
    """Review fleet_shared_key.py: drone B's ping -> edge A, edge A's response -> drone B, and
    drone B's confirmation (read off its path) -> edge A."""
    attacker = attacker_socket(a)
    n_up = len(b.relay.up)
    relay_handshake(attacker, last_ping(b.relay.up), a.edge.address, b.onboard, settle)
    for d in [d for d in b.relay.up[n_up:] if not is_data(d)]:
        attacker.sendto(d, a.edge.address)
    settle()


def test_two_pairs_sharing_a_key_survive_a_cross_relayed_handshake(worlds):
    """Before: both pairs lost their link for good (A 0/0, B 0/0 commands/odometry in 30 s)."""
    a, b, settle = two_pairs_one_key(worlds)
    assert fleet_traffic(a, b, 1.0) == (10, 10, 10, 10)
    cross_relay(a, b, settle)
    assert b.onboard.sessions.current.peer == b.edge.instance
    assert a.edge.sessions.current.peer == a.onboard.instance
    assert fleet_traffic(a, b, 30.0) == (300, 300, 300, 300)


def test_link_names_keep_pairs_that_share_a_key_apart(worlds):
    """With a link name per pair in the key schedule, B's records do not even open at edge A."""
    a, b, settle = two_pairs_one_key(worlds, links=("drone-a", "drone-b"))
    auth, answered = a.edge.stats.drops["auth"], a.edge.stats.control_sent
    cross_relay(a, b, settle)
    assert a.edge.stats.drops["auth"] == auth + 1 and a.edge.stats.control_sent == answered   # no response
    assert fleet_traffic(a, b, 10.0) == (100, 100, 100, 100)


# ---------------------------------------------------------------------------------------- M1
@pytest.mark.parametrize("target", ["edge", "onboard"])
@pytest.mark.parametrize("ids", ["instance", "session"])
@pytest.mark.parametrize("source", ["elsewhere", "the peer"])
def test_forgeries_copying_the_pairings_ids_are_bounded_and_shed(worlds, target, ids, source):
    """Review M1 (shed_bypass.py): 300 forgeries in one wake-up with the pairing's clear-text ids
    (the peer's instance id with the control flag, or the live traffic session id). Before: all
    300 AEAD-opened, none shed, from anywhere. Now from elsewhere they are others (64 looked at),
    and from the peer's own address (spoofed) at most _URGENT_FAILS / _URGENT_CONTROL more; the
    legitimate datagram read after them from the peer is still handled first."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    ep = w.edge if target == "edge" else w.onboard
    p = ep.sessions.current
    control = ids == "instance"
    sid = p.peer if control else p.rx_sid
    flags = (wire.FLAG_UP if target == "edge" else 0) | (wire.FLAG_CONTROL if control else 0)
    topic = 0 if control else (ODOM if target == "edge" else CMD)
    sender = attacker_socket(w) if source == "elsewhere" else w.relay.sock
    for i in range(300):
        hdr = wire.pack_header(flags, topic, 0, 1, sid, 10 ** 6 + i, 0)
        sender.sendto(hdr + os.urandom(wire.CONTROL_LEN + 16), ep.address)
    if source == "elsewhere":                                        # the real peer's datagram, last
        (w.onboard.send(ODOM, b"legit") if target == "edge" else w.edge.send(CMD, b"legit"))
        w.relay.pump(w.clock.t)
    before = dict(ep.stats.drops)
    delivered = len((w.got_edge if target == "edge" else w.got_onboard).items)
    ep.poll(0.5)
    d = {k: v - before.get(k, 0) for k, v in ep.stats.drops.items() if v - before.get(k, 0)}
    urgent = 0 if source == "elsewhere" else (_URGENT_CONTROL if control else _URGENT_FAILS)
    assert d == {"auth": _DEFER_MAX + urgent, "shed": 300 - _DEFER_MAX - urgent}
    if source == "elsewhere":
        assert len((w.got_edge if target == "edge" else w.got_onboard).items) == delivered + 1
    assert traffic(w, 0.3) == (3, 3)


# ---------------------------------------------------------------------------------------- M2
def test_recorded_pings_replayed_from_the_drones_own_address_do_not_starve_its_restart(worlds, key):
    """Review M2 (spoofed_budget.py): pings recorded from three earlier drone runs, replayed at
    100/s from the drone's own NAT address (the relay: a spoofed source, or a restarted edge that
    never saw them) each opened as a new record and spent that address's response budget (10/s).
    Before: paired only when the recording ran out. The edge now refuses unpaired records much
    older than the newest it had from that address (the live drone's), before the budget."""
    w = worlds()
    recorder = attacker_socket(w)
    recording = []
    for _ in range(3):                                   # three earlier runs, 100 s of pings each
        old = w.make_onboard(key, peer=recorder.getsockname())
        for _ in range(200):
            w.clock.t += 0.5
            old.tick()
        old.close()
        recording += [d for d, _ in received(recorder)]
    assert len(recording) == 600
    sent = [0]
    next_at = [w.clock.t]

    def replay():
        while w.clock.t >= next_at[0] and sent[0] < len(recording):
            w.relay.sock.sendto(recording[sent[0]], w.edge.address)   # from the drone's NAT address
            sent[0] += 1
            next_at[0] += 1 / 100.0
        return w.onboard is not None and w.paired()

    w.onboard.close()
    w.onboard = None
    w.run_until(lambda: replay() and False, 1.0)          # the drone is down while the replay runs
    w.onboard = w.make_onboard(key)                       # its restart
    took = w.run_until(replay, 5.0)
    w.run_until(lambda: replay() and False, 3.0)
    drops = w.edge.stats.drops
    print("M2 replay at 100/s from the drone's address: paired after %s s, %d replayed, edge drops %s"
          % (took, sent[0], {k: v for k, v in drops.items() if v}))
    assert took is not None and took < 1.2
    assert drops["stale_control"] >= sent[0] - 100 - 10      # all but the first second's, about
    assert w.edge.sessions.current.peer == w.onboard.instance
    assert traffic(w, 1.0) == (10, 10)


# ---------------------------------------------------------------------------------------- L1
@pytest.mark.parametrize("step", [-0.2, -0.3, -1.0, -5.0])
def test_a_backward_step_of_the_edge_clock_is_followed_within_the_failsafe_timeout(worlds, step):
    """Review L1 (clock_step.py): a step back of the edge's wall clock just after a ping was
    answered made every command look `step` older; none passed until the next scheduled ping,
    0.57 s later (the failsafe's timeout is 0.25 s). The first too_old now sends a ping at once."""
    f = Flight(worlds)
    w = f.w
    w.relay.hold = lambda d, direction, now: now + 0.031            # 31 ms each way (40 in 10 ms steps)
    assert w.run_until(w.paired, 2.0) is not None
    f.fly(3.0)
    last_ping = w.onboard._last_keepalive
    w.run_until(lambda: w.clock.t >= last_ping + 0.1, 1.0)         # its answer is in
    offset = [EDGE_CLOCK_OFFSET]
    w.edge.wall_ns = lambda: int(round((w.clock.t + offset[0]) * 1e9))
    pings = len(w.relay.up)
    t_step = w.clock.t
    offset[0] += step
    f.fly(3.0)
    times = [t for t, _ in f.delivered if t > t_step - 1.0]
    gap = longest_gap(times)
    refused = w.onboard.stats.topics[CMD].drops["too_old"]
    print("L1 edge clock step %+.1f s: %d refused too_old, longest gap %.3f s, link clock steps %d"
          % (step, refused, gap, getattr(w.onboard.link_clock, "steps", -1)))
    assert gap < 0.25 - 0.05 and 1 <= refused <= 4
    assert w.onboard.link_clock.steps == 1 and pings < len(w.relay.up)
    if step > -0.3:            # a bigger step is the arbiter's a_min check's (README "Command freshness")
        assert f.engaged() == [] and len(f.flown) == len(f.delivered)


def test_the_early_ping_is_rate_limited_and_not_repeated_while_nothing_passes(worlds):
    """Held commands (review H1) make every command too_old: one early ping, not one each."""
    f = Flight(worlds)
    w = f.w
    assert w.run_until(w.paired, 2.0) is not None
    f.fly(1.0)
    sent = w.onboard.stats.control_sent
    w.relay.hold = lambda d, direction, now: now + 1.0 if is_data(d) else None
    f.fly(2.0)
    extra = w.onboard.stats.control_sent - sent - 4             # 4 keepalives in 2 s
    assert w.onboard.stats.topics[CMD].drops["too_old"] >= 25 and extra == 1

