"""The state estimator's logic on a scripted delayed loop (model plant, no ROS)."""
import numpy as np
import pytest

from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.model import integrate
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import ModelParams

EXACT_STAMPS = {"stamp_noise": 0.0}   # these balls are stamped at capture: no bridge jitter in the model

P = ModelParams()
TS = 1.0 / 30


def _sample(t, x, active=True):
    return OdometrySample(t, x[0:3].copy(), x[3:6].copy(), x[6], x[7], 0.0, active)


class DelayedLoop:
    """Commands sent at k*TS (edge time = source time here) act on board d_down later; loop-backs
    and odometry come up d_up later. The plant is the model itself, so a correct rollout with
    correct bookkeeping must match it to integration tolerance."""

    def __init__(self, d_down, d_up, n_cmds=40, seed=3):
        rng = np.random.default_rng(seed)
        self.d_down, self.d_up = d_down, d_up
        self.u = [P.hover_input() + rng.normal(0, [0.02, 0.1, 0.1]) for _ in range(n_cmds)]

        # plant state at each instant a command lands (hover from t = 0 until the first)
        self.edges = [0.0] + [k * TS + d_down for k in range(n_cmds)]
        self.states = [np.array([0, 1, 0.8, 0, 0, 0, 0, 0.0])]
        for i in range(1, len(self.edges)):
            self.states.append(self._advance(i - 1, self.edges[i]))

    def _advance(self, i, t):
        u = P.hover_input() if i == 0 else self.u[i - 1]
        return integrate(self.states[i], u, P, t - self.edges[i], 0.0005)

    def truth(self, t):
        """Plant state at source time t."""
        i = int(np.searchsorted(self.edges, t, side="right")) - 1
        return self._advance(i, t)

    def events(self, t_end, odom_period=0.01):
        """(edge time, kind, payload) in arrival order."""
        ev = []
        for k, u in enumerate(self.u):
            s = k * TS
            if s > t_end:
                break
            ev.append((s, "cmd", (k + 1, s, u)))
            ev.append((s + self.d_down + self.d_up, "loopback", (k + 1, s, u)))
        for i in range(int(t_end / odom_period)):
            t_m = i * odom_period
            ev.append((t_m + self.d_up, "odom", t_m))
        return sorted((e for e in ev if e[0] <= t_end), key=lambda e: (e[0], e[1] != "cmd"))


def _run(core, loop, t_end, check=None):
    for t, kind, pay in loop.events(t_end):
        if kind == "cmd":
            core.on_command(pay[0], pay[1], pay[2], TS)
        elif kind == "loopback":
            core.on_loopback(pay[0], pay[1], pay[2], TS, t)
        else:
            core.on_uav_odometry(_sample(pay, loop.truth(pay)), t)
            if check is not None:
                check(t, pay, core.predict_uav(t))


def test_tau_hat_converges_and_rollout_matches_the_plant():
    loop = DelayedLoop(d_down=0.04, d_up=0.027)
    # the bookkeeping exactly: the observer's interval-averaged input is not exact to 1e-6
    core = StateEstimatorCore(P, {"predictor": "rollout", "disturbance": {"enabled": False}})
    errors = []

    def check(t, t_m, pred):
        if t > 0.3:  # once loop-backs have arrived
            assert pred.active and pred.tau == pytest.approx(0.067, abs=1e-9)
            assert pred.measurement_stamp == t_m and pred.last_cmd_seq > 0
            errors.append(np.abs(pred.x - loop.truth(t_m + pred.tau)).max())

    _run(core, loop, 1.0, check)
    assert core.delay.tau_hat == pytest.approx(0.067, abs=1e-9) and core.delay.samples == 28  # loop-backs back by t = 1 s
    assert len(errors) > 50 and max(errors) < 1e-6


def test_the_observer_learns_nothing_from_the_exact_model_and_costs_under_a_millimetre():
    loop = DelayedLoop(d_down=0.04, d_up=0.027)
    # the model plant has no rotor lag: the observer's lag model off, as for any plant without one
    core = StateEstimatorCore(P, {"predictor": "rollout", "disturbance": {"thrust_time_constant": 0.0}})
    errors, ds = [], []

    def check(t, t_m, pred):
        if t > 0.3:
            errors.append(np.abs(pred.x[0:3] - loop.truth(t_m + pred.tau)[0:3]).max())
            ds.append(np.abs(pred.disturbance).max())

    _run(core, loop, 1.0, check)
    assert core.observer.counters["updates"] > 50
    assert max(ds) < 0.05 and max(errors) < 1e-3


def test_paper_predictor_is_close_but_not_exact():
    loop = DelayedLoop(d_down=0.04, d_up=0.027)
    core = StateEstimatorCore(P, {"predictor": "paper"})
    pos_err = []
    _run(core, loop, 1.0, lambda t, t_m, pred: t > 0.3 and pos_err.append(
        np.linalg.norm(pred.x[:3] - loop.truth(t_m + pred.tau)[:3])))
    assert 1e-6 < max(pos_err) < 5e-3


def test_tau_includes_the_age_of_the_odometry():
    core = StateEstimatorCore(P, {"delay": {"prior": 0.05}})
    core.on_uav_odometry(_sample(1.0, np.zeros(8)), arrival=2.0)
    assert core.predict_uav(2.03).tau == pytest.approx(0.08)
    assert core.predict_uav(1.9).tau == pytest.approx(0.05) and core.counters["negative_age"] == 1
    assert core.predict_uav(3.0).tau == 0.5 and core.counters["tau_clamped"] == 1  # max_tau


def test_compensation_off_passes_odometry_through():
    loop = DelayedLoop(d_down=0.04, d_up=0.027)
    core = StateEstimatorCore(P, {"compensation": False, "predictor": "rollout"})
    seen = []

    def check(t, t_m, pred):
        np.testing.assert_array_equal(pred.x, loop.truth(t_m))
        seen.append((pred.tau, pred.predictor, pred.last_cmd_seq))

    _run(core, loop, 0.5, check)
    assert set(seen) == {(0.0, "none", 0)}
    assert core.delay.tau_hat == pytest.approx(0.067)  # the delay is still estimated


def test_invalid_and_stale_inputs_are_counted():
    core = StateEstimatorCore(P)
    assert not core.predict_uav(0.0).active and core.counters["uav_no_odometry"] == 1
    assert not core.predict_obstacle(0.0).active and core.counters["obstacle_none"] == 1
    assert not core.on_uav_odometry(None, 1.0, "non_finite")
    assert core.on_uav_odometry(_sample(1.0, np.zeros(8)), 1.01)
    assert not core.on_uav_odometry(_sample(0.99, np.zeros(8)), 1.02)  # out of order
    assert not core.on_uav_odometry(_sample(1.0, np.zeros(8)), 1.03)   # repeated stamp
    c = core.counters
    assert (c["uav_odom_non_finite"], c["uav_odom_out_of_order"], c["uav_odom_accepted"]) == (1, 2, 1)
    pred = core.predict_uav(1.02)
    assert pred.active and core.counters["uav_no_command"] == 1  # no loop-back yet: hover assumed


def _ball(t, p0=(1.0, 0.0, 1.0), v0=(-2.0, 0.0, 3.0), t0=5.0, active=True):
    """A ball in free fall from p0, v0 at t0, its odometry at t (the exact velocity in its twist)."""
    dt = t - t0
    p = np.array(p0) + np.array(v0) * dt + [0, 0, -0.5 * 9.81 * dt * dt]
    return OdometrySample(t, p, np.array(v0) + [0, 0, -9.81 * dt], 0, 0, 0, active)


@pytest.mark.parametrize("model", ["ballistic", "kalman"])
def test_obstacle_confirmed_predicted_stale_and_inactive(model):
    core = StateEstimatorCore(P, {"delay": {"prior": 0.1}, "obstacle_model": model, "obstacles": EXACT_STAMPS})
    core.on_obstacle_odometry(_ball(5.0), 5.0)
    first = core.predict_obstacles(5.0)      # one position: the velocity is unknown, not active
    assert [(o.id, o.track, o.samples, o.state.active) for o in first] == [(0, "tentative", 1, False)]
    assert first[0].velocity_sigma > 1.0
    for k in (1, 2):
        core.on_obstacle_odometry(_ball(5.0 + 0.01 * k), 5.0 + 0.01 * k)
    o, = core.predict_obstacles(5.02)
    assert o.state.active and o.track == "confirmed" and o.state.tau == pytest.approx(0.1)
    assert o.state.predictor == model and o.state.measurement_stamp == 5.02 and o.position_sigma < 0.01
    np.testing.assert_allclose(o.state.x, np.concatenate([_ball(5.12).position, _ball(5.12).velocity]),
                               atol=1e-3 if model == "kalman" else 1e-12)
    assert core.predict_obstacle(5.02).active          # the old single-obstacle call still works
    ended, = core.predict_obstacles(5.6)               # no odometry for 0.58 s > obstacle_max_age
    assert (ended.track, ended.state.active) == ("ended", False) and core.predict_obstacles(5.61) == []
    assert core.status()["obstacle_track_ended_stale"] == 1
    core.on_obstacle_odometry(_ball(5.7), 5.7)         # a new track, then the source marks it inactive
    core.on_obstacle_odometry(_ball(5.71, active=False), 5.71)
    assert [o.track for o in core.predict_obstacles(5.71)] == ["ended"]
    assert core.counters["obstacle_inactive"] == 1 and core.status()["obstacle_track_ended_inactive"] == 1
    assert not core.on_obstacle_odometry(None, 5.72, "bad_quaternion")
    assert core.counters["obstacle_odom_bad_quaternion"] == 1


def test_loopbacks_unknown_duplicate_and_absurd():
    core = StateEstimatorCore(P)
    u = P.hover_input()
    # a loop-back of a command this node never saw: still a delay sample, and recorded
    tau_new, status = core.on_loopback(7, 1.0, u, TS, 1.07)
    assert tau_new == pytest.approx(0.07) and status == "ok" and core.counters["cmd_old_unknown_seq"] == 1
    assert core.history.get(7) is not None and core.delay.samples == 1
    assert core.on_loopback(7, 1.0, u, TS, 1.09)[1] == "duplicate" and core.delay.samples == 1
    core.on_command(8, 1.033, u, TS)
    core.on_loopback(8, 1.033, u, TS, 6.033)  # 5 s: after an outage
    assert core.delay.tau_hat == pytest.approx(0.07) and core.counters["delay_rejected_above_max"] == 1
    s = core.status()
    assert s["delay_rejected"] == 1 and s["history_unknown_loopback"] == 1 and s["predictor"] == "rollout"


def test_bad_settings_raise():
    with pytest.raises(ValueError):
        StateEstimatorCore(P, {"predicter": "paper"})
    with pytest.raises(ValueError):
        StateEstimatorCore(P, {"obstacle_model": "kepler"})
    with pytest.raises(ValueError):
        StateEstimatorCore(P, {"predictor": "magic"})
    with pytest.raises(ValueError):
        StateEstimatorCore(P, {"delay": {"methd": "ewma"}})   # the nested set rejects typos too


def test_core_takes_the_typed_set_as_shipped():
    from paced5g_control.config_files import shipped
    from paced5g_control.params import EstimatorConfig

    cfg = shipped().state_estimator
    core = StateEstimatorCore(P, cfg)
    assert core.cfg is cfg and core.predictor.name == cfg.predictor and core.delay.method == cfg.delay.method
    assert StateEstimatorCore(P).cfg == EstimatorConfig()


# --- time sanity, flight volume, clock offset ------------------------------------------------------

HOVER = np.array([0.0, 1.0, 0.8, 0, 0, 0, 0, 0.0])


def _stream(core, t0, t1, d_up=0.03, offset=0.0, bogus=None, kind="uav", period=0.01):
    """Odometry measured every ``period`` in [t0, t1) (edge time), stamped on a clock ``offset``
    ahead, arriving d_up later; ``bogus``: {index: stamp shift}. Returns the accepted flags."""
    feed = core.on_uav_odometry if kind == "uav" else core.on_obstacle_odometry
    out = []
    for i in range(int(round((t1 - t0) / period))):
        t = t0 + i * period
        shift = (bogus or {}).get(i, 0.0)
        out.append(feed(_sample(t + offset + shift, HOVER), t + d_up))
    return out


def _loopbacks(core, t0, t1, offset=0.0, d_down=0.035, d_up=0.03, seq0=1):
    """Commands every TS in [t0, t1), each looped back with the drone's clock (edge + offset)."""
    u = P.hover_input()
    seq = seq0
    for k in range(int(round((t1 - t0) / TS))):
        t = t0 + k * TS
        core.on_command(seq, t, u, TS)
        core.on_loopback(seq, t, u, TS, t + d_down + d_up, onboard_stamp=t + d_down + offset)
        seq += 1
    return seq


@pytest.mark.parametrize("kind", ["uav", "obstacle"])
def test_a_stamp_100_s_in_the_future_is_refused_and_locks_nothing_out(kind):
    core = StateEstimatorCore(P)
    ok = _stream(core, 0.0, 3.0, bogus={50: 100.0}, kind=kind)
    c = core.counters
    assert ok[50] is False and all(ok[:50]) and all(ok[51:])
    assert (c[kind + "_odom_future"], c[kind + "_odom_out_of_order"], c[kind + "_odom_resync"]) == (1, 0, 0)


def test_a_bogus_first_stamp_is_resynchronised_after_resync_after():
    core = StateEstimatorCore(P)
    ok = _stream(core, 0.0, 2.0, bogus={0: 100.0})
    c = core.counters
    # refused as out of order (older than the bogus baseline) for 0.2 s, then the newest is taken
    refused = ok.index(True, 1) - 1               # 0.2 s at 100 Hz: 20 (21 with the float rounding)
    assert c["uav_odom_resync"] == 1 and refused == c["uav_odom_out_of_order"] and 20 <= refused <= 21
    assert all(ok[refused + 1:])
    assert c["uav_observer_reset"] == 1           # the baseline moved back in time: d re-learnt
    assert core.observer.stamp == pytest.approx(1.99)      # and it goes on learning from the new baseline
    w = core.pop_warnings()
    assert len(w) == 1 and w[0][0] == "uav_resync" and "uav odometry refused (out_of_order)" in w[0][1]
    assert core.pop_warnings() == []


def test_resync_needs_the_refused_samples_to_keep_coming():
    core = StateEstimatorCore(P)
    assert core.on_uav_odometry(_sample(1.0, HOVER), 1.03)
    # two future stamps 1 s apart are two episodes, not 1 s of refusals
    assert not core.on_uav_odometry(_sample(5.0, HOVER), 1.04)
    assert not core.on_uav_odometry(_sample(6.0, HOVER), 2.04)
    assert core.counters["uav_odom_future"] == 2 and core.counters["uav_odom_resync"] == 0


def test_a_delay_drop_on_a_reordering_link_is_not_refused():
    # the uplink delay drops 320 -> 60 ms; the tunnel (latest only) drops the older ones in flight,
    # so the edge sees a stamp 260 ms ahead of the last one with almost no arrival gap
    core = StateEstimatorCore(P)
    assert all(_stream(core, 0.0, 2.0, d_up=0.06))
    assert all(_stream(core, 2.0, 5.0, d_up=0.32))
    assert all(_stream(core, 5.0, 6.0, d_up=0.06))
    assert core.counters["uav_odom_future"] == 0


def test_the_clock_offset_is_learnt_published_and_rejects_future_odometry():
    core = StateEstimatorCore(P)
    assert not core.predict_uav(0.0).clock_synced
    seq = _loopbacks(core, 0.0, 1.0, offset=-0.2)        # the drone's clock 0.2 s behind
    assert core.clock_synced and core.clock_offset == pytest.approx(-0.2 + 0.0025, abs=0.003)
    assert core.clock_offset_error == pytest.approx(0.0325, abs=0.001)
    # a first odometry measured "after" its arrival on the offset's reckoning: refused
    assert not core.on_uav_odometry(_sample(1.0 - 0.2 + 0.1, HOVER), 1.0)
    assert core.counters["uav_odom_future"] == 1
    assert all(_stream(core, 1.0, 2.0, offset=-0.2))
    pred, ob = core.predict_uav(2.0), core.predict_obstacle(2.0)
    for p in (pred, ob):
        assert p.clock_synced and (p.clock_offset, p.clock_offset_error) == (core.clock_offset,
                                                                              core.clock_offset_error)
    # only loop-backs that matched a command from cmd_stamped feed it
    n = core.clock.samples
    core.on_loopback(seq + 5, 2.0, P.hover_input(), TS, 2.07, onboard_stamp=50.0)    # unknown seq
    core.on_command(seq + 6, 2.1, P.hover_input(), TS)
    core.on_loopback(seq + 6, 2.05, P.hover_input(), TS, 2.17, onboard_stamp=50.0)   # mismatch
    core.on_loopback(seq - 1, 0.0 + (seq - 2) * TS, P.hover_input(), TS, 2.2, onboard_stamp=50.0)  # duplicate
    assert core.clock.samples == n
    assert core.status()["clock_samples"] == n and core.status()["clock_synced"] is True


def test_a_step_of_the_drone_clock_resyncs_odometry_and_clock_within_a_fraction_of_a_second():
    core = StateEstimatorCore(P)
    seq = _loopbacks(core, 0.0, 2.0, offset=0.0)
    assert all(_stream(core, 0.0, 2.0))
    # at t = 2 s the drone's clock steps 0.3 s forward: odometry and loop-back stamps alike
    ok = []
    for k in range(30):                                    # 1 s of both, interleaved
        t = 2.0 + k * TS
        seq = _loopbacks(core, t, t + TS, offset=0.3, seq0=seq)
        ok += _stream(core, t, t + TS, offset=0.3)
    c = core.counters
    assert c["uav_odom_resync"] == 1 and ok.count(False) == c["uav_odom_future"] <= 22
    assert all(ok[ok.index(True):])
    assert core.clock.restarts == 1 and core.clock_offset == pytest.approx(0.3025, abs=0.003)
    assert ("clock_offset" in dict(core.pop_warnings())) and core.clock.changes == 1


def test_odometry_outside_the_volume_or_too_fast_is_refused_like_nan():
    core = StateEstimatorCore(P)
    far = HOVER.copy()
    far[0] = 1e6
    fast = HOVER.copy()
    fast[3:6] = [15.0, 15.0, 0.0]                           # 21 m/s
    assert not core.on_uav_odometry(_sample(1.0, far), 1.03)
    assert not core.on_uav_odometry(_sample(1.01, fast), 1.04)
    low = HOVER.copy()
    low[2] = -1.5
    assert not core.on_obstacle_odometry(_sample(1.0, low), 1.03)
    assert core.on_obstacle_odometry(_sample(1.01, far, active=False), 1.04)   # absent: position unused
    assert core.on_uav_odometry(_sample(1.02, HOVER), 1.05)
    c = core.counters
    assert (c["uav_odom_outside_volume"], c["uav_odom_too_fast"], c["obstacle_odom_outside_volume"]) == (1, 1, 1)
    assert c["uav_odom_accepted"] == 1 and not core.predict_obstacle(1.05).active


def test_a_prediction_leaving_the_volume_is_inactive():
    core = StateEstimatorCore(P, {"delay": {"prior": 0.2}, "disturbance": {"enabled": False}, "obstacles": EXACT_STAMPS})
    edge = HOVER.copy()
    edge[2], edge[5] = 9.9, 3.0                             # climbing at 3 m/s, 10 cm below the top
    assert core.on_uav_odometry(_sample(1.0, edge), 1.0)
    pred = core.predict_uav(1.0)
    assert not pred.active and core.counters["uav_prediction_outside_volume"] == 1
    np.testing.assert_array_equal(pred.x, edge)             # the measurement, never the absurd state
    for k in range(3):                                      # a ball 5 cm inside the volume, leaving it
        core.on_obstacle_odometry(_ball(1.0 + 0.01 * k, (9.95, 0.0, 1.0), (1.0, 0.0, 0.0), 1.0), 1.0 + 0.01 * k)
    o, = core.predict_obstacles(1.02)                       # 0.2 s ahead it is out: published inactive
    assert o.track == "confirmed" and not o.state.active and core.status()["obstacle_track_prediction_at_end"] == 1
    core.cfg.obstacles.volume_max = (20.0, 20.0, 20.0)      # the tracker's box larger: the flight volume says it
    assert not core.predict_obstacles(1.02)[0].state.active and core.counters["obstacle_prediction_outside_volume"] == 1


def test_prediction_fields_are_appended_with_defaults():
    from paced5g_control.estimation_core import Prediction

    p = Prediction(True, np.zeros(8), 0.1, 1.0, 1.1, "rollout", 3)
    assert (p.disturbance_state, p.clock_offset, p.clock_offset_error, p.clock_synced, p.yaw) == \
        ("off", 0.0, 0.0, False, 0.0)
    assert Prediction._fields[-4:] == ("clock_offset", "clock_offset_error", "clock_synced", "yaw")


def test_a_blind_command_is_not_recorded_so_the_rollout_keeps_the_last_flown_one():
    """The onboard arbiter does not fly BLIND commands: the firmware holds the last setpoint until
    the failsafe takes over, and that is what the rollout must assume."""
    from paced5g_msgs.modes import HEALTH_BLIND, HEALTH_DEGRADED

    tilt = np.array([P.mass * P.gravity, 0.0, 0.3])     # pitched: accelerates along +x
    level = P.hover_input()

    def predicted_vx(blind):
        core = StateEstimatorCore(P, {"delay": {"prior": 0.1}, "disturbance": {"enabled": False}})
        core.on_command(1, 0.0, tilt, TS)
        core.on_loopback(1, 0.0, tilt, TS, 0.05)
        core.on_uav_odometry(_sample(0.06, np.zeros(8)), arrival=0.07)
        status = core.on_command(2, TS, level, TS, health=HEALTH_BLIND if blind else HEALTH_DEGRADED)
        return status, core.predict_uav(0.07).x[3], core.counters["cmd_stamped_blind"]

    status, vx_blind, n_blind = predicted_vx(True)
    status_flown, vx_flown, n_flown = predicted_vx(False)
    assert status == "blind" and n_blind == 1 and status_flown != "blind" and n_flown == 0
    # pitched for the whole horizon when the level command was blind, only for its first Ts otherwise
    assert vx_blind > 1.5 * vx_flown > 0.0
