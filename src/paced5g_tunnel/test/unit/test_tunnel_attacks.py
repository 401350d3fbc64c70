"""Issue #13's measured weaknesses, one test each, on real loopback sockets with one simulated
clock (tunnel_syncworld): each failed on the code before #13 and passes after.

- restart replay, both ways: a restarted endpoint must deliver nothing of a recording;
- hold-and-release: a downlink held a little longer for each command must hand the drone to its
  failsafe, not keep it flying ever older commands;
- nine-datagram starvation: nine recorded datagrams replayed round-robin must not keep a
  restarted drone from pairing;
- address redirect by relay: no replayed or relayed datagram may steer the edge's downlink.
"""
import struct

from tunnel_syncworld import EDGE_CLOCK_OFFSET, attacker_socket, is_data, received

from paced5g_tunnel.onboard import EDGE, FAILSAFE, CommandArbiter

CMD, ODOM, CMD_OLD = 1, 2, 4


def test_restarted_drone_delivers_no_recorded_command(worlds, key):
    """Issue item 1: the drone's tunnel restarts, the edge keeps its session; the recording of
    the edge's commands before the restart is replayed into the new process."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    for i in range(50):
        w.edge.send(CMD, b"old command %d" % i)
        w.advance(1 / 30.0)
    assert len(w.got_onboard.items) == 50
    recording = [d for d in w.relay.down if is_data(d, CMD)]
    w.onboard.close()
    got = []
    w.onboard = w.make_onboard(key, handler=lambda t, o, p, d: got.append(p))
    old_peer = w.edge.sessions.current.sid
    assert w.run_until(lambda: w.paired() and w.edge.sessions.current.sid != old_peer, 2.0) is not None
    base = w.onboard.stats.datagrams
    for d in recording:                                             # before the next real command
        w.relay.sock.sendto(d, w.onboard.address)
    w.settle()
    assert w.onboard.stats.datagrams - base == len(recording)
    assert got == []                                                # none of the 50 delivered
    w.edge.send(CMD, b"new command")
    w.advance(0.01)
    assert got == [b"new command"]


def test_restarted_edge_delivers_no_recorded_odometry_or_loopback(worlds, key):
    """The mirror case: the edge restarts on its port, the drone keeps its session."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    for i in range(30):
        w.onboard.send(ODOM, b"old odometry %d" % i)
        w.onboard.send(CMD_OLD, b"old loop-back %d" % i)
        w.advance(0.01)
    recording = [d for d in w.relay.up if is_data(d)]
    assert len(recording) == 60
    port = w.edge.address[1]
    w.edge.close()
    got = []
    w.edge = w.make_edge(key, handler=lambda t, o, p, d: got.append(p), listen="127.0.0.1:%d" % port)
    old_peer = w.onboard.sessions.current.sid
    assert w.run_until(lambda: w.paired() and w.onboard.sessions.current.sid != old_peer, 2.0) is not None
    base = w.edge.stats.datagrams
    for d in recording:
        w.relay.sock.sendto(d, w.edge.address)
    w.settle()
    assert w.edge.stats.datagrams - base == len(recording)
    assert got == []                                                # none of the 60 delivered
    w.onboard.send(ODOM, b"new odometry")
    w.advance(0.01)
    assert got == [b"new odometry"]


def test_hold_and_release_hands_the_drone_to_its_failsafe(worlds):
    """Issue item 2: an on-path attacker delays each command a little more than the one before
    (0.025 s more per second, 0.25 s per 10 s: within the stamp check's max_age of the last
    10 s' minimum, so the a_min check alone follows it), releasing them in order. Pings pass."""
    arbiter = CommandArbiter(unlock_rate=0.0)
    flown = []                                                      # (receipt, true age) of flown commands

    def on_command(topic, obj, payload, delivery):
        seq, stamp = struct.unpack(">Qd", payload)
        now = w.clock.t
        if arbiter.on_command(0.265, 0.0, 0.0, 0.0, now, seq=seq, stamp=stamp, onboard_clock=now) is None:
            return False
        flown.append((now, now - (stamp - EDGE_CLOCK_OFFSET)))
        return True

    w = worlds(onboard_handler=on_command)
    assert w.run_until(w.paired, 2.0) is not None
    t0 = w.clock.t
    w.relay.hold = lambda d, direction, now: (now + 0.025 * (now - t0)
                                              if direction == "down" and is_data(d) else None)
    modes, seq, next_cmd = [], 0, w.clock.t
    while w.clock.t - t0 < 40.0:
        if w.clock.t >= next_cmd:
            seq += 1
            w.edge.send(CMD, struct.pack(">Qd", seq, w.clock.t + EDGE_CLOCK_OFFSET))
            next_cmd += 1 / 30.0
        w.advance(0.01)
        arbiter.tick(w.clock.t)
        modes.append((w.clock.t - t0, arbiter.mode))
    oldest = max(age for _, age in flown)
    engaged = [t for t, m in modes if m == FAILSAFE]
    print("hold-and-release: %d flown, oldest %.3f s; failsafe from %s s"
          % (len(flown), oldest, "%.2f" % engaged[0] if engaged else "never"))
    assert engaged, "the failsafe never engaged (oldest flown command %.2f s)" % oldest
    # no command older than RTT (0 here) + transit_margin (0.15 s) is flown; the failsafe takes
    # over 0.25 s after the last fresh one, once the delay, plus the relay's 10 ms steps (ages
    # arrive as multiples of 10 ms) and the clock's drift allowance, passes the margin: 5.2-6.0 s in
    assert oldest <= 0.15 + 1e-6
    assert 5.2 + 0.25 - 0.02 <= engaged[0] <= 6.0 + 0.25 + 0.02
    assert all(m == FAILSAFE for t, m in modes if t > engaged[0])
    assert w.onboard.stats.topics[CMD].drops["too_old"] > 1000
    assert [m for t, m in modes if t < 3.0][-1] == EDGE


def test_nine_recorded_datagrams_do_not_starve_a_restarted_drone(worlds, key):
    """Issue item 3: one authenticated datagram from each of nine earlier runs, replayed
    round-robin at 200/s from one address, while a restarted drone tries to pair."""
    w = worlds()
    recorder = attacker_socket(w)
    recorder_port = recorder.getsockname()[1]
    recording = []
    for _ in range(9):                                              # nine earlier runs of the drone
        old = w.make_onboard(key, peer=("127.0.0.1", recorder_port))
        old.tick()                                                  # its first ping
        old.close()
        recording += [d for d, _ in received_blocking(recorder, 1)]
    assert len(recording) == 9
    attacker = attacker_socket(w)
    sent = [0]

    def replay_then_advance():
        attacker.sendto(recording[sent[0] % 9], w.edge.address)
        sent[0] += 1
        return w.paired()

    w.onboard.close()                                               # the drone is down ...
    w.onboard = None
    w.run_until(lambda: replay_then_advance() and False, 1.0, dt=0.005)   # ... while the replay runs
    w.onboard = w.make_onboard(key)                                 # the restarted drone: starts now
    took = w.run_until(replay_then_advance, 5.0, dt=0.005)
    print("nine-datagram replay: paired after %s s, %d replays; edge drops %s"
          % (took, sent[0], dict(w.edge.stats.drops)))
    assert took is not None and took < 1.0
    assert w.edge.stats.drops["replay"] >= sent[0] - 9 - 50           # every repeat refused as a replay
    w.onboard.send(ODOM, b"after")
    w.advance(0.01)
    assert w.got_edge.payloads() == [b"after"]


def received_blocking(sock, n, timeout=2.0):
    import select
    out = []
    while len(out) < n and select.select([sock], [], [], timeout)[0]:
        out += received(sock)
    return out


def test_a_replayed_old_edge_datagram_cannot_redirect_the_downlink(worlds, key):
    """Issue item 4, the relay trick: an off-path attacker replays an authentic datagram of an
    earlier edge run to the drone and relays whatever the drone answers to the edge."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    # an earlier edge run the drone never paired with: its datagrams, recorded
    old = worlds()
    assert old.run_until(old.paired, 2.0) is not None
    old.edge.send(CMD, b"old")
    old.advance(0.5)
    old_dgrams = list(old.relay.down)
    assert any(is_data(d) for d in old_dgrams) and any(not is_data(d) for d in old_dgrams)
    attacker = attacker_socket(w)
    relayed = 0
    for d in old_dgrams:
        attacker.sendto(d, w.onboard.address)
        w.settle()
        for data, _ in received(attacker):                            # what the drone answered, relayed
            attacker.sendto(data, w.edge.address)
            relayed += 1
        w.settle()
    assert relayed == 0                                                # the drone answers its peer only
    assert w.edge.peer_addr == w.relay.address
    for i in range(30):
        w.edge.send(CMD, b"c%d" % i)
        w.advance(1 / 30.0)
    assert len(received(attacker)) == 0 and len(w.got_onboard.payloads("cmd_stamped")) == 30


def test_a_withheld_datagram_sent_from_elsewhere_does_not_move_the_edge(worlds):
    """Issue item 4, first half: an unseen sequence number inside the window (a datagram the
    attacker kept back) arrives from the attacker's address after newer ones."""
    w = worlds()
    assert w.run_until(w.paired, 2.0) is not None
    w.relay.hold = lambda d, direction, now: now + 100.0 if direction == "up" and is_data(d) else None
    w.onboard.send(ODOM, b"withheld")
    w.advance(0.01)
    withheld = [h[2] for h in w.relay.held]
    assert len(withheld) == 1
    w.relay.held.clear()
    w.relay.hold = lambda d, direction, now: None
    w.onboard.send(ODOM, b"newer")
    w.advance(0.01)
    attacker = attacker_socket(w)
    attacker.sendto(withheld[0], w.edge.address)
    w.settle()
    assert w.edge.peer_addr == w.relay.address
    w.edge.send(CMD, b"to the drone")
    w.advance(0.01)
    assert received(attacker) == [] and w.got_onboard.payloads("cmd_stamped") == [b"to the drone"]
