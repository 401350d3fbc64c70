"""The state estimator pod's logic without ROS: delay estimate, command bookkeeping, predictions.

The node (nodes/state_estimator) converts messages and calls these methods with edge-clock
times in seconds; every odd input is dropped here and counted in ``counters``.

Timing (docs/interfaces.md, "Timing of a prediction"): an odometry measured at t_m reaches the
edge at t_rx; the prediction made at edge time ``now`` is for t_m + tau with
``tau = tau_hat + (now - t_rx)``, the moment a command stamped ``now`` lands on the drone.
The obstacle uses its own t_rx, so both predictions refer to the same instant.

The disturbance observer (disturbance_observer.py) learns from every accepted UAV odometry,
with the commands the loop-backs say acted since the previous one; its estimate d goes into
the UAV prediction (and from there, in PredictedState, to the MPC).

What odometry is used (each refusal counted as ``<kind>_odom_<reason>``, kind uav or obstacle):
values no flight produces (odometry.limit_problem: ``outside_volume``, ``too_fast``; for the
obstacle only while active) and stamps that cannot be right (odometry.StampGate:
``out_of_order``, not newer than the last accepted, so the predictor always starts from the
newest sample and the observer never learns from a reordered one; ``future``, after the
arrival on the clock offset's reckoning or jumping ahead of the recent samples; ``late``, measured
``limits.late_tolerance`` longer before its arrival than the recent samples, e.g. the queue a
stalled link releases: predicting from it as if fresh would steer from where the drone was seconds
ago). When a stream has been refused for ``limits.resync_after`` (only late ones:
``limits.late_resync_after``) while samples kept coming, the newest becomes the new baseline (``<kind>_odom_resync``, a warning). For the UAV that also restarts the clock
offset estimate (the drone's clock stamps both its odometry and the loop-backs: a lasting
disagreement means the clock stepped; three loop-backs re-establish it) and, when the baseline
moved back in time, resets the disturbance observer (d re-learnt, about 1 s); a forward move
goes through the observer's own gap logic (p, v re-initialised, d kept).

The onboard clock offset (clock_offset.py) is learnt from loop-backs that matched a recorded
command and carry an onboard_stamp; every Prediction carries it. A prediction that leaves the
flight volume is published inactive (``<kind>_prediction_outside_volume``).

Obstacles (issue #17): every ball is its own stream, by the id of its child_frame_id
(obstacle_tracker.obstacle_id), with its own StampGate, and its own ballistic Kalman filter in
obstacle_tracker.ObstacleTracker (counters ``obstacle_track_*``). ``obstacle_model`` kalman
predicts from the filter; ballistic and euler (the paper's eq. 15) from the ball's latest
odometry as before, with the filter's track life, sigmas and activation rule.
"""
import collections
import math

import numpy as np

from paced5g_control.clock_offset import ClockOffsetEstimator
from paced5g_control.command_history import CommandHistory
from paced5g_control.delay_estimator import make_delay_estimator
from paced5g_control.disturbance_observer import DisturbanceObserver
from paced5g_control.obstacle_tracker import ENDED, ObstacleTracker
from paced5g_control.odometry import StampGate, inside_volume, limit_problem, state_vector
from paced5g_control.params import EstimatorConfig, typed
from paced5g_control.predictor import OBSTACLE_MODELS, make_predictor
from paced5g_msgs.modes import HEALTH_BLIND, HEALTH_OPTIMAL

Prediction = collections.namedtuple(
    "Prediction", "active x tau measurement_stamp measurement_received predictor last_cmd_seq disturbance "
                  "disturbance_state clock_offset clock_offset_error clock_synced yaw")
Prediction.__new__.__defaults__ = (np.zeros(3), "off", 0.0, 0.0, False, 0.0)
Prediction.__doc__ = ("A prediction: active (False: no valid state), x (ndarray(8) UAV, ndarray(6) "
                      "obstacle [p, v]), tau [s], measurement_stamp [s source clock], "
                      "measurement_received [s edge], predictor name, last_cmd_seq (0: none), "
                      "disturbance d ndarray(3) [m/s^2] and the observer's state (UAV only), the "
                      "onboard clock's offset (onboard = edge + clock_offset) [s], its error [s] and "
                      "whether it is known (clock_synced; False: offset 0), the measured yaw [rad] (UAV "
                      "only: the model has none, the mpc holds it apart).")

MAX_WARNINGS = 64   # pending operator warnings kept (the oldest go first)

ObstaclePrediction = collections.namedtuple(
    "ObstaclePrediction", "id state position_sigma velocity_sigma track samples")
ObstaclePrediction.__doc__ = ("One ball's track (as paced5g_msgs/PredictedObstacle): id, state (a Prediction, x "
                              "ndarray(6) [p, v]), the predicted position's / velocity's largest per-axis sigma "
                              "[m, m/s], track (tentative | confirmed | ended), samples the filter has taken.")

# applied_seq: command applied on board when the odometry was taken; elapsed: for how long [s]
_Received = collections.namedtuple("_Received", "sample arrival applied_seq elapsed")


def looped_recently(previous, rec, cfg):
    """True when both samples saw a command whose loop-back came within ``input_timeout``: the
    drone was flying the edge's commands (not a failsafe's, not a lost link's last one)."""
    return rec.applied_seq is not None and previous.elapsed <= cfg.input_timeout \
        and rec.elapsed <= cfg.input_timeout


class StateEstimatorCore:
    """Delay estimator + command history + predictor, fed with plain numbers."""

    def __init__(self, params, cfg=None, nmpc=None):
        """``params``: ModelParams; ``cfg``: an EstimatorConfig (or its mapping; None: defaults);
        ``nmpc``: the NmpcConfig whose input bounds say when a command is saturated (None: never)."""
        c = typed(EstimatorConfig, cfg)
        self.cfg = c
        self.params = params
        self.compensation = c.compensation
        name = c.predictor if self.compensation else "none"
        kw = {"paper": {"position_velocity": c.paper_position_velocity},
              "rollout": {"max_step": c.rollout_max_step}}.get(name, {})
        self.predictor = make_predictor(name, params, **kw)
        self.obstacle_model = c.obstacle_model
        self._predict_obstacle = OBSTACLE_MODELS.get(self.obstacle_model)   # None: kalman
        self.tracker = ObstacleTracker(c.obstacles, params.gravity)
        self.obstacle_max_age = c.obstacle_max_age
        self.max_tau = c.max_tau
        self.delay = make_delay_estimator(c.delay)
        self.history = CommandHistory(c.history_size)
        self.observer = DisturbanceObserver(params, c.disturbance)
        self.clock = ClockOffsetEstimator(c.clock_window, c.clock_rtt_margin)
        self.limits = c.limits
        self._gates = {"uav": StampGate(c.limits), "obstacle": StampGate(c.limits)}
        self.nmpc = nmpc
        self.counters = collections.Counter()
        self._uav = None
        self._obstacle = {}             # ball id -> _Received, its latest accepted odometry
        self._obstacle_sent = None      # (any live track, edge time) of the last obstacles published
        self._warnings = collections.deque(maxlen=MAX_WARNINGS)   # the ROS-free loops never pop them

    def pop_warnings(self):
        """What happened since the last call that an operator should hear about, as (kind, text):
        kind "uav_resync", "obstacle_resync" or "clock_offset"; the node logs them (throttled)."""
        out = list(self._warnings)
        self._warnings.clear()
        return out

    @property
    def clock_offset(self):
        """Onboard clock - edge clock [s] (0 while not synced)."""
        return self.clock.offset if self.clock.synced else 0.0

    @property
    def clock_offset_error(self):
        """Half the width of the interval the offset is known to lie in [s] (0 while not synced)."""
        return self.clock.error if self.clock.synced else 0.0

    @property
    def clock_synced(self):
        return self.clock.synced

    def _clock_fields(self):
        return self.clock_offset, self.clock_offset_error, self.clock_synced

    # --- inputs -----------------------------------------------------------------------------
    def on_command(self, seq, stamp, u, duration, health=HEALTH_OPTIMAL):
        """A command the MPC sent (cmd_stamped). Returns CommandHistory's status, or "blind".

        A BLIND command is not flown (the onboard arbiter treats it as silence), so it is not
        recorded: the rollout then holds the last command flown, as the firmware does until the
        failsafe engages."""
        if health == HEALTH_BLIND:
            self.counters["cmd_stamped_blind"] += 1
            return "blind"
        status = self.history.record_command(seq, stamp, u, duration)
        self.counters["cmd_stamped_" + status] += 1
        return status

    def on_loopback(self, seq, stamp, u, duration, arrival, onboard_stamp=0.0):
        """A loop-back (cmd_old) that reached the edge at ``arrival`` [s]. Returns (tau_new, status).

        tau_new = arrival - stamp feeds the delay estimator, whether or not the seq is known (the
        stamp travels with the command). An unknown seq (sent before this node started, or its
        cmd_stamped lost) is recorded from the loop-back's own payload; a duplicate is ignored;
        one whose stamp is not the recorded command's ("mismatch", an MPC run before a restart)
        still gives a delay sample but does not mark any command as applied. ``onboard_stamp``
        [s, drone clock at receipt; 0: not provided] feeds the clock offset estimate, only from
        a loop-back that matched a command recorded from cmd_stamped ("ok", "reordered").
        """
        status = self.history.record_loopback(seq, arrival, stamp)
        if status in ("ok", "reordered"):
            self._clock_sample(stamp, onboard_stamp, arrival)
        if status == "unknown":
            self.counters["cmd_old_unknown_seq"] += 1
            if self.history.record_command(seq, stamp, u, duration) in ("ok", "late"):
                status = self.history.record_loopback(seq, arrival, stamp)
        self.counters["cmd_old_" + status] += 1
        tau_new = float(arrival) - float(stamp)
        if status != "duplicate":
            self.delay.update(tau_new)
            if self.delay.last_reason is not None:
                self.counters["delay_rejected_" + self.delay.last_reason] += 1
        return tau_new, status

    def _clock_sample(self, stamp, onboard_stamp, arrival):
        c = self.clock
        changes = c.changes
        c.add(stamp, onboard_stamp, arrival)    # a sample it cannot use: counted there (clock_skipped_*)
        if c.changes != changes:
            before, after = c.last_change
            self._warnings.append(("clock_offset", "onboard clock offset changed: %+.3f -> %+.3f s (+-%.3f s)"
                                  % (before, after, c.error)))

    def _accept(self, kind, sample, reason, arrival, stream=None):
        """Validity, limits and time sanity of one sample of stream ``stream`` (default: ``kind``;
        each ball is a stream). Returns (accepted, resync)."""
        if sample is None:
            self.counters["%s_odom_%s" % (kind, reason)] += 1
            return False, False
        why = limit_problem(sample, self.limits) if kind == "uav" or sample.active else None
        if why is not None:
            self.counters["%s_odom_%s" % (kind, why)] += 1
            return False, False
        gate = self._gates.get(kind if stream is None else stream)
        if gate is None:
            gate = self._gates[stream] = StampGate(self.limits)
        before = gate.last_stamp
        why, resync = gate.check(sample.stamp, arrival, self.clock.offset if self.clock.synced else None)
        if why is not None and not resync:
            self.counters["%s_odom_%s" % (kind, why)] += 1
            return False, False
        if resync:
            self.counters["%s_odom_resync" % kind] += 1
            self._warnings.append((kind + "_resync", "%s odometry refused (%s) for %.2f s: resynchronised to "
                                   "stamp %.3f s (was %s)" % (kind, why, self.limits.resync_after, sample.stamp,
                                                             "none" if before is None else "%.3f s" % before)))
        self.counters["%s_odom_accepted" % kind] += 1
        return True, resync

    def on_uav_odometry(self, sample, arrival, reason=None):
        """A UAV odometry (odometry.odometry_from_msg's result) that arrived at ``arrival`` [s].

        Returns True when accepted (valid, plausible, a sane stamp, or a resync)."""
        arrival = float(arrival)
        accepted, resync = self._accept("uav", sample, reason, arrival)
        if not accepted:
            return False
        seq = self.history.applied_seq(arrival)
        looped = self.history.loopback_arrival(seq) if seq is not None else None
        previous = self._uav
        if resync:
            previous = None         # no input span across the old baseline
            if math.isfinite(self.observer.stamp) and sample.stamp <= self.observer.stamp:
                self.observer.reset()
                self.counters["uav_observer_reset"] += 1
            self.clock.restart()
        self._uav = _Received(sample, arrival, seq, 0.0 if looped is None else max(0.0, arrival - looped))
        self._observe(previous, self._uav)
        return True

    def _observe(self, previous, rec):
        """Feed the observer the sample and the input since ``previous`` (None: not known to be ours)."""
        c = self.cfg.disturbance
        u, saturated = None, False
        if previous is not None and previous.applied_seq is not None and looped_recently(previous, rec, c):
            span = rec.sample.stamp - previous.sample.stamp
            cmds = self.history.commands_since(previous.applied_seq, span, previous.elapsed)
            if cmds:
                u = [(cm.u, cm.duration) for cm in cmds]
                saturated = self._saturated([float(cm.u[0]) for cm in cmds], c.saturation_margin)
        self.observer.update(rec.sample.stamp, state_vector(rec.sample), u, saturated)

    def _saturated(self, thrusts, margin):
        """A thrust (of the list ``thrusts`` [N]) at its bound: the motors may then clip, and the
        thrust the observer assumes is not the one flown. (An angle at its bound is not: the
        observer uses the measured attitude.)"""
        n = self.nmpc
        if n is None:
            return False
        return min(thrusts) <= n.thrust_min + margin or max(thrusts) >= n.thrust_max - margin

    def on_obstacle_odometry(self, sample, arrival, reason=None, obstacle_id=0):
        """One ball's odometry (``obstacle_id`` from obstacle_tracker.obstacle_id; None: not a ball,
        counted ``obstacle_odom_unknown_id``). Only its stamp, position and activity feed the
        filter; the velocity is the ballistic / euler models'. Returns True when the tracker took
        it (a new, updated, gated, restarted or ended track)."""
        arrival = float(arrival)
        if obstacle_id is None:
            self.counters["obstacle_odom_unknown_id"] += 1
            return False
        stream = ("obstacle", obstacle_id)
        if stream not in self._gates:
            self._forget_idle_balls()
        accepted, resync = self._accept("obstacle", sample, reason, arrival, stream)
        if not accepted:
            return False
        if resync:
            # the source's clock moved (it stepped back: the gate took a new baseline); the track's
            # filter lives on the old clock, so every sample would be out of order until it went stale
            self.tracker.forget(obstacle_id, "resync")
        if not sample.active:
            self.counters["obstacle_inactive"] += 1
        status = self.tracker.update(obstacle_id, sample.stamp, sample.position, arrival, sample.active)
        if status in ("dropped_max_tracks", "out_of_order", "ignored"):
            return False
        self._obstacle[obstacle_id] = _Received(sample, arrival, None, 0.0)
        return True

    def _forget_idle_balls(self):
        """Before a StampGate for one more ball id: beyond 4 x max_tracks of them, forget the ids
        without a track, so a source inventing ids cannot grow the node's memory."""
        if len(self._gates) - 1 >= 4 * self.cfg.obstacles.max_tracks:
            live = {tr.id for tr in self.tracker.tracks()}
            for key in [k for k in self._gates if k != "uav" and k[1] not in live]:
                del self._gates[key]
                self._obstacle.pop(key[1], None)

    # --- outputs ----------------------------------------------------------------------------
    def _tau(self, now, arrival):
        if not self.compensation or self.predictor.name == "none":
            return 0.0
        age = float(now) - arrival
        if age < 0.0:
            self.counters["negative_age"] += 1
            age = 0.0
        tau = self.delay.tau_hat + age
        if tau > self.max_tau:
            self.counters["tau_clamped"] += 1
            tau = self.max_tau
        return tau

    def predict_uav(self, now):
        """The UAV state at the moment a command sent at edge time ``now`` lands."""
        rec = self._uav
        if rec is None:
            self.counters["uav_no_odometry"] += 1
            return Prediction(False, np.zeros(8), 0.0, 0.0, 0.0, self.predictor.name, 0, np.zeros(3), "off",
                              *self._clock_fields())
        tau = self._tau(now, rec.arrival)
        est = self.observer.estimate()      # with compensation off too: tau = 0 but the bias is real
        d = est.d
        x_meas = state_vector(rec.sample)
        cmds = []
        if tau > 0.0:
            if rec.applied_seq is not None:
                cmds = self.history.commands_since(rec.applied_seq, tau, rec.elapsed)
            if not cmds:
                self.counters["uav_no_command"] += 1   # predictor assumes hover
        try:
            x = self.predictor.predict(x_meas, tau, [(c.u, c.duration) for c in cmds], d)
        except ValueError:
            x = np.full(8, np.nan)
        used = cmds[:1] if self.predictor.name == "paper" else cmds
        last_seq = used[-1].seq if used else 0
        active = bool(np.all(np.isfinite(x)))
        if not active:
            self.counters["uav_prediction_non_finite"] += 1
            x = x_meas
        elif not inside_volume(x[0:3], self.limits):
            self.counters["uav_prediction_outside_volume"] += 1
            active, x = False, x_meas
        self.counters["uav_predictions"] += 1
        return Prediction(active, x, tau, rec.sample.stamp, rec.arrival, self.predictor.name, last_seq, d,
                          est.state, *self._clock_fields(), yaw=float(rec.sample.yaw))

    def predict_obstacles(self, now):
        """Every ball's track at the same instant as :meth:`predict_uav`, as ObstaclePrediction,
        sorted by id. A track that ended (floor, bounce, volume, inactive, no sample for
        ``obstacle_max_age``) is in it once, inactive, and then forgotten."""
        self.tracker.expire(now, self.obstacle_max_age)
        clock = self._clock_fields()
        out = [self._predict_track(tr, now, clock) for tr in self.tracker.tracks()]
        self.tracker.prune()
        return out

    def _predict_track(self, tr, now, clock):
        name = self.obstacle_model if self.predictor.name != "none" else "none"
        rec = self._obstacle.get(tr.id)
        kalman = name == "kalman" or rec is None
        stamp, arrival = (tr.stamp, tr.arrival) if kalman else (rec.sample.stamp, rec.arrival)
        tau = 0.0 if tr.state == ENDED else self._tau(now, arrival)
        p, v, sp, sv = tr.predict(tau)
        if not kalman:
            s = rec.sample
            p, v = (s.position, s.velocity) if name == "none" else self._predict_obstacle(
                s.position, s.velocity, tau, self.params.gravity)
        x = np.array([p[0], p[1], p[2], v[0], v[1], v[2]], dtype=float)
        active = self.tracker.active(tr, p, sp)
        if active and not np.all(np.isfinite(x)):
            self.counters["obstacle_prediction_non_finite"] += 1
            active, x = False, np.array(tr.p + tr.v, dtype=float)
        elif active and not inside_volume(x[0:3], self.limits):
            self.counters["obstacle_prediction_outside_volume"] += 1
            active = False
        if active:
            self.counters["obstacle_predictions"] += 1
        state = Prediction(active, x, tau, stamp, arrival, name, 0, np.zeros(3), "off", *clock)
        return ObstaclePrediction(tr.id, state, sp, sv, tr.state, tr.samples)

    def predict_obstacle(self, now):
        """The old single obstacle (kept for callers not yet on :meth:`predict_obstacles`): the
        active track of lowest id, else an inactive Prediction."""
        preds = self.predict_obstacles(now)
        for o in preds:
            if o.state.active:
                return o.state
        if preds:
            return preds[0].state
        self.counters["obstacle_none"] += 1
        name = self.obstacle_model if self.predictor.name != "none" else "none"
        return Prediction(False, np.zeros(6), 0.0, 0.0, 0.0, name, 0, np.zeros(3), "off", *self._clock_fields())

    def obstacles_to_publish(self, now):
        """:meth:`predict_obstacles` at ``now`` if it is to be published, else None (counted
        ``obstacle_unchanged``). While any track exists (tentative, confirmed, or ended and not
        yet reported) it goes out with every UAV prediction (the same instant as the UAV's, what
        the avoidance needs); with none, when that became so and then every
        ``obstacle_keepalive``: the mpc keeps the last it got, so "no obstacle" stays known, a
        restarted mpc learns it within that period, and the 100 Hz "no obstacle" of a simulator
        whose balls wait to be thrown is not paid for."""
        preds = self.predict_obstacles(now)
        live = any(o.track != ENDED for o in preds)
        last = self._obstacle_sent
        if preds or last is None or last[0] or not 0.0 <= float(now) - last[1] < self.cfg.obstacle_keepalive:
            self._obstacle_sent = (live, float(now))   # an end reported: "none" from then on
            return preds
        self.counters["obstacle_unchanged"] += 1
        return None

    def status(self):
        """All counters and the delay estimator's state, flat (for diagnostics and logs)."""
        d = dict(self.counters)
        d.update(("delay_" + k, v) for k, v in self.delay.status().items())
        d.update(("history_" + k, v) for k, v in self.history.counters.items())
        d.update(("disturbance_" + k, v) for k, v in self.observer.status().items())
        d.update(("clock_" + k, v) for k, v in self.clock.status().items())
        d.update(("obstacle_track_" + k, v) for k, v in self.tracker.counters.items())
        d["obstacle_tracks"] = self.tracker.live()
        d["predictor"] = self.predictor.name
        d["compensation"] = self.compensation
        return d

