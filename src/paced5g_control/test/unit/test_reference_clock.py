"""The reference clock: the shape pauses while no command is looped back and is rejoined at
bounded speed (paced5g_control.reference_clock). Outages are replayed as loop-back gaps at 30 Hz
with the drone tracking the reference perfectly while the loop flies and held where the
brief's failsafe leaves it during the gap."""

import numpy as np
import pytest

from paced5g_control.params import OdometryLimits, TrajectoryConfig
from paced5g_control.reference_clock import (
    IDLE,
    PAUSED,
    REJOIN,
    RUN,
    ReferenceClock,
    RejoinProfile,
    lap,
    nearest_tau,
    rate_ramp,
)
from paced5g_control.trajectory import make_shape, sample_horizon

DT, N = 1.0 / 30.0, 75          # nmpc.Ts, N + extra_points
RTT = 0.07                      # first loop-back after the first command
SHAPE_SPEED = 0.5               # fast_circle


def replay(cfg, outages=(), drone_in_outage=None, t_start=0.5, duration=30.0, drone0=(0.0, 1.0, 0.0),
           odometry_from=0.0):
    """Fly ``cfg`` through loop-back gaps [(start, length)]; returns per-tick records.

    The drone sits at ``drone0`` until the shape starts, then is where the reference is, except
    during a gap: ``drone_in_outage(frozen point, reference at the gap's start)``.
    """
    ck = ReferenceClock(cfg, t=0.0)
    recs, drone, at_gap = [], np.asarray(drone0, dtype=float), None
    for k in range(int(round(duration / DT))):
        t = k * DT
        gap = any(t0 <= t < t0 + d for t0, d in outages)
        if not gap:
            at_gap = None
        elif at_gap is None:
            at_gap = ck.reference(t)[0]
        if ck.phase == PAUSED and drone_in_outage is not None:
            drone = np.asarray(drone_in_outage(ck._frozen[0], at_gap), dtype=float)
        elif ck.phase != IDLE and not gap:
            drone = ck.reference(t)[0]
        if t >= odometry_from:
            ck.on_odometry(t, drone)
        events = []
        if abs(t - t_start) < DT / 2:
            events.append(ck.start(t))
        if t > t_start + RTT and not gap and ck.phase != IDLE:
            events.append(ck.on_loopback(t))
        _record(ck, t, events, drone, recs)
    return ck, recs


def _record(ck, t, events, drone, recs):
    """Tick the clock at ``t`` and keep what it publishes (no horizon before it is ready)."""
    events.append(ck.tick(t))
    ready = ck.ready(t)
    P, V, A = ck.sample_horizon(t, DT, N) if ready else (None, None, None)
    recs.append(dict(t=t, phase=ck.phase, event=any(events), P=P, V=V, A=A, ready=ready, drone=drone.copy()))


def consecutive_jump(recs):
    """Largest gap between two consecutive horizons at the same time, over ticks without an event."""
    worst = 0.0
    for a, b in zip(recs, recs[1:]):
        if a["P"] is not None and b["P"] is not None and not b["event"]:
            worst = max(worst, float(np.abs(a["P"][1:] - b["P"][:-1]).max()))
    return worst


def peak_speed(recs, since=0.0):
    return max(float(np.linalg.norm(r["V"], axis=1).max()) for r in recs if r["P"] is not None and r["t"] >= since)


def fine_check(ck, t0, t1, step=1e-3):
    """Max |dp|/step and |dv|/step of the composite sampled finely (no events in between)."""
    ts = np.arange(t0, t1, step)
    pv = [ck.reference(t) for t in ts]
    P, V = np.array([x[0] for x in pv]), np.array([x[1] for x in pv])
    return (float(np.linalg.norm(np.diff(P, axis=0), axis=1).max() / step),
            float(np.linalg.norm(np.diff(V, axis=0), axis=1).max() / step), P, V)


CFG = TrajectoryConfig(hold=4.0)


@pytest.mark.parametrize("outage, below", [(1.0, 0.0), (1.0, 0.6), (4.0, 0.6)])
def test_outage_pauses_then_rejoins_without_a_dash(outage, below):
    t_out = 12.0
    ck, recs = replay(CFG, [(t_out, outage)], lambda frozen, _at: frozen - [0.0, 0.0, below])
    phases = [r["phase"] for r in recs]
    t_pause = next(r["t"] for r in recs if r["phase"] == PAUSED)
    assert t_out + CFG.pause_after <= t_pause < t_out + CFG.pause_after + 2 * DT
    paused = [r for r in recs if r["phase"] == PAUSED]
    assert all(not r["V"].any() and not r["A"].any() for r in paused)              # at rest, whole horizon
    assert np.ptp(np.array([r["P"][0] for r in paused]), axis=0).max() == 0.0      # one point
    # frozen at the shape's point of the last loop-back (the tick before the gap)
    base = make_shape(CFG)
    t_last = max(r["t"] for r in recs if r["t"] < t_out)
    np.testing.assert_allclose(paused[0]["P"][0], base(t_last - 0.5)[0], atol=1e-9)
    # back: the first loop-back starts the rejoin at the drone
    back = next(r for r in recs if r["t"] > t_pause and r["phase"] != PAUSED)
    assert back["t"] == pytest.approx(t_out + outage, abs=DT)
    np.testing.assert_allclose(back["P"][0], back["drone"], atol=1e-9)
    assert consecutive_jump(recs) < 1e-3
    assert peak_speed(recs) <= max(CFG.rejoin_speed, SHAPE_SPEED) + 1e-9
    # back on the shape at full rate after the rejoin and the ramp, from where it froze
    assert phases[-1] == RUN
    t_r, tau_r, ramp = ck._run
    assert ramp == CFG.ramp_time
    np.testing.assert_allclose(base(tau_r)[0], paused[0]["P"][0], atol=1e-12)
    r_end = recs[-1]
    np.testing.assert_allclose(r_end["P"][0], base(tau_r + (r_end["t"] - t_r) - 0.5 * ramp)[0], atol=1e-9)
    assert np.linalg.norm(r_end["V"][0]) == pytest.approx(SHAPE_SPEED)
    line = RejoinProfile([0, 0, 0], [0, 0, below], CFG.rejoin_speed, CFG.rejoin_accel)
    assert t_r - back["t"] == pytest.approx(line.duration, abs=1e-9)   # then ramp_time to full rate


def test_rejoin_and_ramp_are_continuous_and_bounded_on_a_fine_grid():
    ck = ReferenceClock(CFG, t=0.0)
    ck.on_odometry(0.0, [0.0, 1.0, 0.0])
    ck.start(0.0)
    for k in range(1, 300):                 # 10 s of loop-backs, then a gap
        ck.on_loopback(k * DT)
        ck.tick(k * DT)
    t_last = 299 * DT
    ck.tick(t_last + 0.31)
    assert ck.phase == PAUSED
    frozen = ck._frozen[0]
    ck.on_odometry(t_last + 3.0, frozen + [0.3, -0.2, -0.6])
    ck.on_loopback(t_last + 3.0)
    t_j, line, _ = ck._rejoin
    end = t_j + line.duration + CFG.ramp_time + 1.0
    dp, dv, P, V = fine_check(ck, t_j, end)
    assert dp <= max(CFG.rejoin_speed, SHAPE_SPEED) + 1e-6                    # speed bound
    amax_ramp = SHAPE_SPEED ** 2 / CFG.radius + SHAPE_SPEED * 1.5 / CFG.ramp_time
    assert dv <= max(CFG.rejoin_accel, amax_ramp) + 1e-3                       # velocity continuous, accel bounded
    speeds = np.linalg.norm(V, axis=1)
    n_line = int(line.duration / 1e-3)
    assert speeds[:n_line].max() == pytest.approx(CFG.rejoin_speed, abs=1e-6)    # the line cruises at it
    assert speeds[-1] == pytest.approx(SHAPE_SPEED)                              # then the shape at full rate
    # the velocity is the position's derivative (no hidden jump at the switches)
    np.testing.assert_allclose(np.diff(P, axis=0) / 1e-3, 0.5 * (V[1:] + V[:-1]), atol=2e-4)
    for t in (t_j + line.duration, t_j + line.duration + CFG.ramp_time):     # across each switch
        a, b = ck.reference(t - 1e-9), ck.reference(t + 1e-9)
        assert np.abs(a[0] - b[0]).max() < 1e-6 and np.abs(a[1] - b[1]).max() < 1e-6
        assert np.abs(a[2] - b[2]).max() < 1e-5


def test_a_pause_during_a_rejoin_freezes_where_the_reference_was():
    ck = ReferenceClock(CFG, t=0.0)
    ck.on_odometry(0.0, [0.0, 1.0, 0.0])
    ck.start(0.0)
    for k in range(1, 300):
        ck.on_loopback(k * DT)
        ck.tick(k * DT)
    ck.tick(10.4)
    target_tau = ck._frozen[1]
    ck.on_odometry(11.0, ck._frozen[0] - [0.0, 0.0, 0.6])
    ck.on_loopback(11.0)
    assert ck.phase == REJOIN
    ck.on_loopback(12.0)                   # one second into the rejoin, then silence again
    on_line = ck.reference(12.0)[0]
    ck.tick(12.0 + CFG.pause_after + 0.01)
    assert ck.phase == PAUSED
    np.testing.assert_allclose(ck.reference(12.5)[0], on_line, atol=1e-12)
    assert ck._frozen[1] == target_tau     # the shape's clock did not move during the rejoin
    ck.on_odometry(14.0, on_line)          # back: from there to the same shape point
    ck.on_loopback(14.0)
    np.testing.assert_allclose(ck._rejoin[1].p1, ck.shape(target_tau)[0])


def test_no_pause_before_the_shape_starts_and_take_off_is_unchanged():
    # no loop-back at all before start_on's first message: the first point at rest, no pause
    ck, recs = replay(CFG, t_start=5.0, duration=9.0)
    before = [r for r in recs if r["t"] < 5.0 - DT / 2]
    assert all(r["phase"] == IDLE for r in before) and ck.counters["pauses"] == 0
    first = make_shape(CFG)(0.0)[0]
    assert all(np.all(r["P"] == first) and not r["V"].any() for r in before)
    # then exactly today's start: the take-off hold from the start, the shape after it
    today = make_shape(CFG)
    for r in recs:
        if r["t"] >= 5.0 - DT / 2:
            P, V, A = sample_horizon(today, r["t"] - 5.0, DT, N)
            np.testing.assert_allclose(r["P"], P, atol=1e-12)
            np.testing.assert_allclose(r["V"], V, atol=1e-12)
    assert ck.counters["start_rejoins"] == 0


def test_scenario1_take_off_from_the_floor_below_the_first_point_is_todays_start():
    """scenario1: the drone on the floor at (0, 1, 0), the first point (0, 1, 0.8), hold 4 s."""
    for drone in ([0.0, 1.0, 0.0], [0.06, 0.97, 0.0], [0.0, 1.0, 0.85]):
        ck = ReferenceClock(CFG, t=0.0)
        ck.on_odometry(0.1, drone)
        ck.start(0.2)
        assert ck.phase == RUN and ck._run == (0.2, 0.0, 0.0)


def test_start_on_still_waits_for_its_message_and_an_empty_start_on_is_the_node_start():
    ck = ReferenceClock(TrajectoryConfig(hold=1.0), t=0.0)
    ck.on_odometry(0.0, [0.0, 1.0, 0.0])
    for k in range(90):
        ck.tick(k * DT)
    assert ck.phase == IDLE
    ck.start(3.0)
    p, v, _ = ck.reference(3.0 + 1.0 + 0.5)
    np.testing.assert_allclose(p, make_shape(TrajectoryConfig())(0.5)[0], atol=1e-12)


def restart(cfg, drone, odometry_from=0.2, duration=20.0, lag=0.02):
    """A generator respawned at t = 0 while the drone hovers at ``drone`` (the onboard failsafe):
    odometry every tick from ``odometry_from`` (the respawned tunnel), stamped ``lag`` before its
    arrival on the drone's clock (offset 1000 s); the mpc's first command (start_on) one tick
    after the first horizon, loop-backs from then on, the drone on the reference once flown."""
    ck = ReferenceClock(cfg, t=0.0)
    drone, recs, started = np.asarray(drone, dtype=float), [], None
    for k in range(int(round(duration / DT))):
        t = k * DT
        if started is not None and t > started + RTT:
            drone = ck.reference(t)[0]
        if t >= odometry_from:
            ck.on_odometry(t, drone, stamp=1000.0 + t - lag)
        events = []
        if started is None and recs and recs[-1]["ready"]:
            started = t
            events.append(ck.start(t))
        if started is not None and t > started + RTT:
            events.append(ck.on_loopback(t))
        _record(ck, t, events, drone, recs)
    return ck, recs


def reference_jump(recs):
    """Largest step of the reference due now (points[0]) from the previous horizon's point for
    this tick, over all ticks, events included (at an event the horizon's future changes)."""
    pairs = [(a, b) for a, b in zip(recs, recs[1:]) if a["P"] is not None and b["P"] is not None]
    return max(float(np.abs(a["P"][1] - b["P"][0]).max()) for a, b in pairs)


@pytest.mark.parametrize("shape", ["fast_circle", "circle", "figure_eight"])
def test_a_restarted_generator_rejoins_the_shape_where_the_drone_is(shape):
    """Respawned while the drone flies on the far side of the shape: no jump to the first point
    (the fault bench saw 108 and 151 cm): the rejoin goes to the shape's point nearest the drone."""
    cfg = TrajectoryConfig(hold=4.0, shape=shape)
    base = make_shape(cfg)
    tau_drone = 4.0 + 0.55 * lap(base)[1] + 0.007        # past half a lap, off the search grid
    drone = base(tau_drone)[0] + [0.0, 0.0, -0.03]        # a little below the shape
    ck, recs = restart(cfg, drone, duration=12.0)
    assert ck.counters["start_rejoins"] == 1 and ck.phase == RUN
    first = next(r for r in recs if r["ready"])
    np.testing.assert_allclose(first["P"][0], drone)      # the first horizon rests at the drone
    assert not first["V"].any()
    assert consecutive_jump(recs) < 1e-3                  # the horizons agree but at the rejoin start,
    assert reference_jump(recs) < 1e-3                    # where the point due now does not step either
    t_r, tau_r, ramp = ck._run
    assert ramp == cfg.ramp_time
    line = RejoinProfile(drone, base(tau_r)[0], cfg.rejoin_speed, cfg.rejoin_accel)
    assert line.length < 0.04                             # a short line, not ~2 m to the first point
    assert abs(tau_r - tau_drone) <= 0.011                # the nearest point on the 0.02 s grid
    shape_speed = max(float(np.linalg.norm(base(tau)[1])) for tau in np.arange(4.0, 4.0 + lap(base)[1], 0.05))
    assert peak_speed(recs) <= max(cfg.rejoin_speed, shape_speed) + 1e-9


def test_nearest_tau_over_one_lap_of_each_shape():
    for cfg in (TrajectoryConfig(), TrajectoryConfig(shape="circle", hold=2.0), TrajectoryConfig(shape="figure_eight"),
                TrajectoryConfig(shape="waypoints", hold=1.0)):
        shape = make_shape(cfg)
        start, length = lap(shape)
        assert start == cfg.hold and length > 0.0
        for frac in (0.0, 0.3, 0.77):
            found, d = nearest_tau(shape, shape(start + frac * length)[0])
            assert d < 0.011 * 0.71 + 1e-9 and start <= found <= start + length   # <= 0.01 s at <= 0.71 m/s
    hover = make_shape(TrajectoryConfig(shape="hover", hold=3.0))
    assert lap(hover) == (3.0, 0.0) and nearest_tau(hover, [5.0, 5.0, 5.0])[0] == 3.0


def test_without_odometry_a_start_waits_odometry_wait():
    ck = ReferenceClock(CFG, t=0.0)
    ck.start(0.1)
    for t in (0.5, 1.0, 2.99):
        ck.tick(t)
        assert ck.phase == IDLE and not ck.ready(t)    # a respawned tunnel may take seconds
    ck.tick(CFG.odometry_wait)
    assert ck.ready(CFG.odometry_wait) and ck.phase == RUN and ck._run[0] == CFG.odometry_wait


def test_odometry_arriving_late_after_a_restart_still_rejoins_where_the_drone_is():
    """The edge's rosmaster restarted: the tunnel's odometry is back 2 s after the generator."""
    cfg = TrajectoryConfig(hold=4.0)
    drone = make_shape(cfg)(4.0 + 7.0)[0]                 # 3.5 rad round the fast circle: 1.97 m away
    ck, recs = restart(cfg, drone, odometry_from=2.0, duration=10.0)
    assert not any(r["ready"] for r in recs if r["t"] < 2.0 - 1e-9)
    first = next(r for r in recs if r["ready"])
    np.testing.assert_allclose(first["P"][0], drone)
    assert ck.counters["start_rejoins"] == 1 and consecutive_jump(recs) < 1e-3 and reference_jump(recs) < 1e-3
    assert np.linalg.norm(ck.shape(ck._run[1])[0] - drone) < 0.01


@pytest.mark.parametrize("fresh", [False, True])
def test_a_released_queue_of_old_odometry_is_not_the_drone_position(fresh):
    """Link stalled 4 s (the drone descending 0.15 m/s under the failsafe), then its uplink queue
    of 50 Hz odometry arrives in 0.25 s. A loop-back a third into the queue rejoins from the
    frozen point (no fresh odometry); one after the queue and a fresh odometry, from that one.
    By arrival time alone the queue's position of 2.7 s ago (0.2 m off) was the drone."""
    ck = ReferenceClock(CFG, t=0.0)
    ck.start(0.0)
    for k in range(300):                                   # flying the shape, odometry every tick
        t = k * DT
        ck.on_odometry(t, ck.reference(t)[0], stamp=1000.0 + t - 0.02)
        ck.on_loopback(t)
        ck.tick(t)
    t0 = 300 * DT
    ck.tick(t0 + CFG.pause_after + 0.01)
    assert ck.phase == PAUSED
    frozen = ck.reference(t0)[0]
    n = 200
    queue = [(t0 + 4.02 + 0.25 * i / n, frozen - [0.0, 0.0, 0.15 * 4.0 * i / n], 1000.0 + t0 + 4.0 * i / n)
             for i in range(n)]                            # (arrival, position, stamp)
    accepted = ck.counters["odometry"]
    upto = n if fresh else n // 3
    for arrival, p, stamp in queue[:upto]:
        ck.on_odometry(arrival, p, stamp=stamp)
    if fresh:
        assert ck.counters["odometry_late"] >= 0.95 * n    # only the last 0.3 s of the queue is fresh
        t_fresh = queue[-1][0] + 0.02
        below = frozen - [0.0, 0.0, 0.6]
        ck.on_odometry(t_fresh, below, stamp=1000.0 + t_fresh - 0.02)
        ck.on_loopback(t_fresh + 0.01)
        np.testing.assert_allclose(ck._rejoin[1].p0, below, atol=1e-12)
    else:
        assert ck.counters["odometry_late"] == upto and ck.counters["odometry"] == accepted
        assert ck.drone_position(queue[upto][0]) is None  # nothing fresh: the queue refreshed nothing
        ck.on_loopback(queue[upto][0])
        np.testing.assert_allclose(ck._rejoin[1].p0, frozen, atol=1e-12)
        assert np.linalg.norm(queue[upto - 1][1] - frozen) > 0.19   # what arrival time alone took
    assert ck.phase == REJOIN and ck.counters["odometry_resyncs"] == 0


def test_odometry_stamps_are_gated_and_the_limits_are_the_estimators():
    tight = OdometryLimits(volume_min=(-1.0, -1.0, 0.0), volume_max=(1.0, 1.0, 2.0), max_speed=2.0)
    ck = ReferenceClock(CFG, t=0.0, limits=tight)
    ck.on_odometry(0.0, [0.0, 0.0, 3.0], stamp=0.0)                      # outside this volume
    ck.on_odometry(0.0, [0.0, 0.0, 1.0], stamp=0.0, velocity=[3.0, 0.0, 0.0])   # too fast
    ck.on_odometry(0.0, [0.0, 0.0, 1.0], stamp=float("nan"))
    assert ck.drone_position(0.0) is None and not ck.ready(0.0)
    ck.on_odometry(1.0, [0.0, 0.0, 1.0], stamp=0.98)
    ck.on_odometry(1.1, [0.1, 0.0, 1.0], stamp=0.98)                     # not after the last one
    ck.on_odometry(1.2, [0.2, 0.0, 1.0], stamp=1.5)                      # its lag 0.32 s below the others'
    ck.on_odometry(2.0, [0.3, 0.0, 1.0], stamp=1.0)                      # 1 s old on arrival
    c = ck.counters
    assert (c["odometry_outside_volume"], c["odometry_too_fast"], c["odometry_non_finite"], c["odometry_out_of_order"],
            c["odometry_future"], c["odometry_late"], c["odometry"]) == (1, 1, 1, 1, 1, 1, 1)
    np.testing.assert_allclose(ck.drone_position(1.4), [0.0, 0.0, 1.0])
    t = 2.0                 # no lock-out: a lasting step of the lag is taken after late_resync_after
    while t < 3.5:
        t += 0.02
        ck.on_odometry(t, [0.4, 0.0, 1.0], stamp=t - 0.8)
    assert c["odometry_resyncs"] == 1
    np.testing.assert_allclose(ck.drone_position(t), [0.4, 0.0, 1.0])
    ck.on_odometry(t + 0.1, [0.5, 0.0, 1.0])                            # no stamp: the values only
    np.testing.assert_allclose(ck.drone_position(t + 0.1), [0.5, 0.0, 1.0])


def test_when_no_loopback_returns_the_reference_stays_frozen():
    ck, recs = replay(CFG, [(10.0, 100.0)], lambda frozen, _at: frozen - [0, 0, 0.6], duration=20.0)
    assert ck.phase == PAUSED and ck.counters["pauses"] == 1 and ck.counters["rejoins"] == 0


def test_stale_or_absurd_odometry_is_no_drone_position():
    ck = ReferenceClock(CFG, t=0.0)
    ck.on_odometry(1.0, [np.nan, 0.0, 0.8])
    ck.on_odometry(1.0, [0.0, 0.0, 50.0])
    ck.on_odometry(float("inf"), [0.0, 0.0, 0.8])
    assert ck.drone_position(1.0) is None
    assert (ck.counters["odometry_non_finite"], ck.counters["odometry_outside_volume"]) == (2, 1)
    ck.on_odometry(1.0, [0.5, 0.5, 0.8])
    assert ck.drone_position(1.5) is not None and ck.drone_position(1.51) is None
    # a pause whose loop-backs come back without a recent odometry rejoins from the frozen point
    ck.start(1.0)
    ck.tick(1.4)
    assert ck.phase == PAUSED
    frozen = ck.reference(1.4)[0]
    ck.on_loopback(3.0)
    assert ck.phase == REJOIN
    np.testing.assert_allclose(ck.reference(3.0)[0], frozen, atol=1e-12)
    ck.on_loopback(float("nan"))
    assert ck.counters["loopback_non_finite"] == 1


def test_pause_false_is_todays_generator_exactly():
    cfg = TrajectoryConfig(hold=4.0, pause=False)
    shape = make_shape(cfg)
    ck, recs = replay(cfg, [(12.0, 4.0)], lambda frozen, _at: frozen - [0, 0, 0.6], drone0=(0.0, -1.0, 0.8))
    for r in recs:
        assert r["ready"]
        if r["t"] < 0.5 - DT / 2:
            P, V, A = sample_horizon(lambda t: shape(0.0), 0.0, DT, N)
            V, A = 0.0 * V, 0.0 * A
        else:
            P, V, A = sample_horizon(shape, r["t"] - 0.5, DT, N)
        assert np.array_equal(r["P"], P) and np.array_equal(r["V"], V) and np.array_equal(r["A"], A)
    assert ck.counters["pauses"] == ck.counters["rejoins"] == ck.counters["start_rejoins"] == 0


def test_rejoin_profile_short_and_long_lines():
    long_ = RejoinProfile([0, 0, 0], [2.0, 0, 0], 0.3, 0.5)
    short = RejoinProfile([0, 0, 0], [0.05, 0, 0], 0.3, 0.5)
    for prof in (long_, short):
        ts = np.linspace(0.0, prof.duration, 4001)
        s = np.array([prof(t)[0][0] for t in ts])
        v = np.array([prof(t)[1][0] for t in ts])
        a = np.array([prof(t)[2][0] for t in ts])
        assert s[0] == 0.0 and s[-1] == pytest.approx(prof.length)
        assert np.all(np.diff(s) >= -1e-12) and v.max() <= 0.3 + 1e-12 and np.abs(a).max() <= 0.5 + 1e-9
        assert v[0] == 0.0 and abs(v[-1]) < 1e-9
    assert long_.v_peak == 0.3 and short.v_peak < 0.3
    zero = RejoinProfile([1, 1, 1], [1, 1, 1], 0.3, 0.5)
    assert zero.duration == 0.0 and np.all(zero(0.0)[0] == 1.0)


def test_rate_ramp_integrates_its_rate():
    T = 2.0
    es = np.linspace(0.0, 3.0, 30001)
    tau = np.array([rate_ramp(e, T)[0] for e in es])
    r = np.array([rate_ramp(e, T)[1] for e in es])
    np.testing.assert_allclose(np.diff(tau) / np.diff(es), 0.5 * (r[1:] + r[:-1]), atol=1e-6)
    assert rate_ramp(0.0, T)[1:] == (0.0, 0.0) and rate_ramp(T, T)[1:] == (1.0, 0.0)
    assert rate_ramp(1.5, 0.0) == (1.5, 1.0, 0.0)


@pytest.mark.parametrize("bad", [{"pause_after": 0.0}, {"rejoin_speed": -1.0}, {"rejoin_accel": 0.0},
                                 {"ramp_time": -0.1}, {"odometry_wait": -1.0}, {"volume_min": [0, 0, 0]}])
def test_bad_pause_settings_are_a_clear_error(bad):
    with pytest.raises(ValueError, match="trajectory_generator"):
        TrajectoryConfig.from_dict(bad)


def outage_numbers(outage, below, t_out=12.0):
    """What the outage test measures, as one table row (``python test_reference_clock.py``)."""
    ck, recs = replay(CFG, [(t_out, outage)], lambda frozen, _at: frozen - [0.0, 0.0, below])
    t_pause = next(r["t"] for r in recs if r["phase"] == PAUSED)
    i_back = next(i for i, r in enumerate(recs) if r["t"] > t_pause and r["phase"] != PAUSED)
    i_pause = next(i for i, r in enumerate(recs) if r["phase"] == PAUSED)
    back, t_r = recs[i_back], ck._run[0]
    step = lambda i: float(np.linalg.norm(recs[i - 1]["P"][1] - recs[i]["P"][0]))  # noqa: E731
    rejoin_peak = max([float(np.linalg.norm(r["V"][0])) for r in recs if back["t"] <= r["t"] < t_r] or [0.0])
    old = float(np.linalg.norm(make_shape(CFG)(back["t"] - 0.5)[0] - back["drone"]))   # pause: false
    return dict(outage=outage, below=below, peak_speed=peak_speed(recs, since=back["t"]), rejoin_peak=rejoin_peak,
                old_gap_cm=100 * old,
                consecutive_jump_mm=1e3 * consecutive_jump(recs), pause_step_cm=100 * step(i_pause),
                rejoin_step_cm=100 * step(i_back), rejoin_s=t_r - back["t"],
                full_rate_after_s=t_r + CFG.ramp_time - back["t"])


if __name__ == "__main__":
    for o, b in ((1.0, 0.0), (1.0, 0.6), (4.0, 0.6)):
        print(" | ".join("%s %.3g" % kv for kv in outage_numbers(o, b).items()))
