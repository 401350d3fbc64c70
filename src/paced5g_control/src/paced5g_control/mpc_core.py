"""The MPC pod's logic without ROS: input checks, reference alignment, requests, fallback.

Every nmpc.Ts seconds the node takes a stamp ``now`` (before the solve), asks :meth:`MpcCore.prepare`
for a request, calls the optimizer with it and hands the answer (or the failure) to
:meth:`MpcCore.finish`, which returns the command to publish.

Timing (docs/interfaces.md, "Timing of a prediction"). A PredictedState estimates the state at
``measurement_stamp + tau`` on the source clock, i.e. at edge time

    T_x = measurement_received + tau - d_up

(d_up: the uplink delay of that odometry), the moment a command stamped when the prediction
was made lands on the drone (now + solve + d_down). With compensation off (tau = 0) T_x is the
measurement time. ``uplink_delay`` >= 0 fixes d_up. ``uplink_delay`` < 0 ("auto"): once the
state estimator has synchronised the onboard clock (``clock_synced``; onboard = edge +
``clock_offset``, docs/interfaces.md "Clocks"), d_up = measurement_received - (measurement_stamp -
clock_offset) (counted ``clock_offset_used``; outside [0, max_clock_offset] it is clamped and
counted ``uplink_delay_implausible``); before that, d_up = measurement_received -
measurement_stamp when that is plausible (0..max_clock_offset: the clocks agree, as in the
one-machine simulation), else 0 (counted as ``clock_unsynced``: the reference is then up to
d_up late). The reference (points[i] due at header.stamp + i dt) is resampled at
T_x + j Ts, j = 0..N, by cubic Hermite interpolation on positions and velocities (exact for
the sampled shape up to its fourth derivative), extrapolated with constant acceleration for at
most ``max_extrapolation`` seconds beyond its ends and held (zero velocity) further out.

Before the first valid state and reference nothing is sent: the onboard tunnel keeps the
firmware's thrust lock released with zero-thrust commands until the first edge command, and a
command computed without a state would fly blind. Afterwards a step always yields a command:
a stale state (no prediction for ``state_max_age``), an unsolved answer, or a failed, late or
skipped (busy) optimizer call uses the one fallback, contract.fallback_command: the last solved
plan shifted by the steps since, then hover. The optimizer keeps no plan of its own. Hover is
the input that balances gravity and the latest state's disturbance estimate d, so a fallback
does not sink a drone heavier than the model.

A late answer is not wasted: the mpc never waits for a call that outlived ``time_budget``
(bounded_call), but when that call's answer comes in, :meth:`MpcCore.late_answer` makes it the
plan the fallback shifts from, if it is solved and newer than the plan held (counted
``late_answer_adopted``; each command then flown from it ``late_answer_used``). Every request
carries the number of the step it was made for (``info["tag"]`` of :meth:`MpcCore.prepare`), and
a plan's inputs are indexed by steps since its own step, so a plan solved for step k and known at
step k + 2 gives that step its input 2. Its age for the health rule is the time since its own
step's stamp, as for any plan.

Every command sent without a solve of its own step says why in :attr:`MpcCore.cause` (copied into
MpcDiagnostics.status, whose first word the report reads): the counter of its failure,
``optimizer_timeout``, ``optimizer_busy``, ``optimizer_failure``, ``optimizer_unsolved``,
``state_stale``, ``no_state``, ``no_reference``; "" for a solved step.

Health (ControlStamped.health, docs/interfaces.md "Edge health"): every command sent is OPTIMAL
(solved this step on a fresh state), DEGRADED (the shifted plan, at most ``blind_after`` old, on a
fresh state) or BLIND (hover, a stale state, an older plan). BLIND commands are still sent (the
loop-back and the onboard log show the edge is alive) but the onboard arbiter does not fly them:
to the drone they are silence, and its link-loss failsafe takes over.

Obstacles: the last ObstacleSet (PredictedObstacles; the single-obstacle :meth:`MpcCore.on_obstacle`
is a set of one) replaces the one before; a step with none active, or a set older than
``obstacle_max_age``, sends no obstacle (``obstacle_absent``, ``obstacle_stale``); otherwise the
``nmpc.max_obstacles`` active ones nearest to the drone's predicted path go as rows [p, v,
r_extra] with the margin of their uncertainty (obstacle_selection; more: ``obstacles_over_capacity``).

Input times: an input refused for its time (a reference due more than
``reference_future_tolerance`` after its arrival, a prediction made more than
``state_future_tolerance`` after it, or one not newer than the last kept) is counted
(``*_future``, ``*_out_of_order``); so that no refusal locks out later genuine inputs, a stream
whose every input has been refused for ``resync_after`` while inputs keep arriving takes its
newest valid one as the new baseline (``reference_resync``, ``state_resync``,
``obstacle_resync``, with a warning).
"""
import collections
import math

import numpy as np

from paced5g_control.contract import MpcRequest, Plan, clip_command, fallback_command
from paced5g_control.model import NU, NX
from paced5g_control.obstacle_selection import ObstacleInput, ObstacleSet, select
from paced5g_control.yaw_hold import yaw_rate_command
from paced5g_msgs.modes import (
    HEALTH_BLIND,
    HEALTH_DEGRADED,
    HEALTH_NAMES,
    HEALTH_OPTIMAL,
    MODE_NAMES,
    MODE_OPTIMAL,
    MODE_SHIFTED,
    MODE_UNCOMPENSATED,
)

StateInput = collections.namedtuple(
    "StateInput", "x tau measurement_stamp measurement_received made_at active predictor disturbance "
                  "clock_offset clock_synced yaw")
StateInput.__new__.__defaults__ = (None, 0.0, False, 0.0)
StateInput.__doc__ = ("A PredictedState as numbers: x ndarray(8) (obstacle: [p, v] 6), tau [s], "
                      "measurement_stamp [s source clock], measurement_received and made_at [s edge], "
                      "active, predictor name, disturbance d ndarray(3) [m/s^2] (UAV; None: 0), "
                      "clock_offset [s] (onboard = edge + offset) and whether it is known (clock_synced), "
                      "the measured yaw [rad] (UAV; the model has none: yaw_hold).")

MpcOutput = collections.namedtuple("MpcOutput", "u mode seq health")
MpcOutput.__doc__ = ("What MpcCore.finish sends: u ndarray(3) [F N, phi_d rad, theta_d rad], mode and health "
                     "(paced5g_msgs.modes), seq; all None when nothing is sent yet. Its yaw rate: "
                     "MpcCore.yaw_rate_sent.")


def state_input(prediction, made_at):
    """StateInput of an estimation_core.Prediction published at ``made_at`` [s edge]: the MPC's
    side of the uav/ and obstacle/predicted_state topics, without the message in between."""
    p = prediction
    return StateInput(p.x, p.tau, p.measurement_stamp, p.measurement_received, made_at, p.active, p.predictor,
                      p.disturbance, float(getattr(p, "clock_offset", 0.0)), bool(getattr(p, "clock_synced", False)),
                      float(getattr(p, "yaw", 0.0)))


ReferenceInput = collections.namedtuple("ReferenceInput", "stamp dt positions velocities accelerations")
ReferenceInput.__doc__ = "A ReferenceHorizon: stamp of points[0] [s edge], dt [s], three (M, 3) arrays."

COUNTERS = ("steps", "sent", "no_state", "no_reference", "state_invalid", "state_inactive", "state_out_of_order",
            "state_stale", "reference_invalid", "reference_out_of_order", "reference_stale",
            "reference_extrapolated", "reference_clamped", "obstacle_invalid", "obstacle_out_of_order",
            "obstacle_absent", "obstacle_stale", "clock_unsynced", "optimizer_unsolved", "optimizer_failure",
            "optimizer_timeout", "optimizer_busy", "deadline_missed", "not_started", "mode_optimal", "mode_shifted", "mode_hover",
            "mode_uncompensated", "reference_future", "reference_resync", "state_future", "state_resync",
            "obstacle_future", "obstacle_resync", "clock_offset_used", "uplink_delay_implausible",
            "optimizer_abandoned", "health_optimal", "health_degraded", "health_blind",
            "late_answer_adopted", "late_answer_used", "late_answer_superseded", "late_answer_unusable",
            "obstacles_over_capacity")


class Resync:
    """The no-lock-out rule of one input stream: after every input has been refused for its time
    for ``after`` seconds, with no gap longer than that between refusals (inputs keep arriving),
    the next refused one that is otherwise valid is to be taken as the new baseline."""

    def __init__(self, after):
        self.after = float(after)
        self.since = None              # first refusal of the current streak
        self.last = None               # latest refusal

    def accepted(self):
        self.since = self.last = None

    def refused(self, t):
        """A refusal at ``t`` [s]; True: the streak has lasted ``after``, take this input."""
        if self.since is None or not 0.0 <= t - self.last <= self.after:
            self.since = t             # a new streak: the first refusal, or the inputs had stopped
        self.last = t
        return t - self.since >= self.after



def _hermite(p0, v0, p1, v1, a0, a1, h, s):
    """Cubic Hermite on [0, h] at fraction s (arrays of shape (k, 1)): position, velocity, acceleration."""
    s2, s3 = s * s, s * s * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    p = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    v = (d00 * p0 + d10 * h * v0 + d01 * p1 + d11 * h * v1) / h
    a = (1 - s) * a0 + s * a1
    return p, v, a


def sample_reference(ref, t0, dt, n, max_extrapolation):
    """Reference at times t0 + j dt (j = 0..n-1, seconds after ref.stamp).

    Returns (pos, vel, acc) arrays (n, 3) and two sample counts: extrapolated more than one
    reference step beyond an end, and clamped (held) beyond ``max_extrapolation``.
    """
    P, V, A = (np.asarray(a, dtype=float).reshape(-1, 3) for a in (ref.positions, ref.velocities, ref.accelerations))
    m = P.shape[0]
    t = t0 + dt * np.arange(n)
    t_end = (m - 1) * ref.dt
    if m >= 2 and t[0] >= 0.0 and t[-1] <= t_end:      # the usual step: all inside, one interpolation
        i = np.minimum((t / ref.dt).astype(int), m - 2)
        s = ((t - i * ref.dt) / ref.dt)[:, None]
        return _hermite(P[i], V[i], P[i + 1], V[i + 1], A[i], A[i + 1], ref.dt, s) + (0, 0)
    lo, hi = -max_extrapolation, t_end + max_extrapolation
    clamped = (t < lo) | (t > hi)
    tc = np.clip(t, lo, hi)
    inside = (tc >= 0.0) & (tc <= t_end)
    pos, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    if np.any(inside):
        ti = tc[inside]
        i = np.minimum((ti / ref.dt).astype(int), m - 2)
        s = ((ti - i * ref.dt) / ref.dt)[:, None]
        pos[inside], vel[inside], acc[inside] = _hermite(P[i], V[i], P[i + 1], V[i + 1], A[i], A[i + 1], ref.dt, s)
    for mask, k, t_k in ((tc < 0.0, 0, 0.0), (tc > t_end, m - 1, t_end)):
        if np.any(mask):
            d = (tc[mask] - t_k)[:, None]
            pos[mask] = P[k] + V[k] * d + 0.5 * A[k] * d * d
            vel[mask] = V[k] + A[k] * d
            acc[mask] = A[k]
    vel[clamped] = 0.0
    acc[clamped] = 0.0
    far = (t < -ref.dt) | (t > t_end + ref.dt)
    return pos, vel, acc, int(np.sum(far & ~clamped)), int(np.sum(clamped))


class MpcCore:
    """Holds the latest inputs, builds requests, turns answers into safe commands."""

    def __init__(self, cfg, nmpc_cfg, model, warn=None):
        """``warn``: a callable taking a message (the node's rospy.logwarn) for resynchronisations."""
        self.cfg, self.nmpc, self.model = cfg, nmpc_cfg, model
        cfg.check_with(nmpc_cfg)
        self.warn = warn or (lambda _msg: None)
        self.counters = collections.OrderedDict((k, 0) for k in COUNTERS)
        self.state = None
        self.obstacle = None          # the last single-obstacle input (on_obstacle), or None
        self.obstacles = None         # the obstacles the steps use: ObstacleSet, or None
        self.reference = None
        self.resync = {k: Resync(cfg.resync_after) for k in ("state", "obstacle", "reference")}
        self.u_prev = None            # last command sent
        self.seq = 0
        self.plan = Plan()            # last solved plan, for the fallback
        self.plan_stamp = None        # stamp [s edge] of the step that solved it
        self.plan_step = None         # number of that step (the newest solved plan known, used up or not)
        self.step_number = 0          # number of the current step (prepare counts them)
        self.cause = ""               # why the current step's command is not solved ("" if it is)
        self.plan_age = math.inf      # age of the plan behind the last command sent [s] (0: solved then)
        self.compensated = True       # the state of the current step's request was predicted
        self.fresh = False            # the current step built a request: its state is fresh
        self.now = None               # the current step's stamp [s edge]
        self.predicted = None         # predicted positions (K, 3) behind the last command sent, or None
        self.yaw_rate_sent = 0.0      # the yaw hold's rate [rad/s, ENU] of the last command sent (yaw_hold)

    def count(self, key, n=1):
        self.counters[key] = self.counters.get(key, 0) + n

    # --- inputs ---------------------------------------------------------------------------
    def _timely(self, kind, t_new, newer, ahead, tolerance, arrival):
        """The time checks of an otherwise valid input of stream ``kind``: refused (counted) when it
        is ``ahead`` of its ``arrival`` [s edge, None: unknown, not checked] by more than
        ``tolerance`` or not ``newer`` than the last kept; True when it is to be kept, also as the
        new baseline after ``resync_after`` of refusals (:class:`Resync`, measured on ``arrival``,
        else on the input's own time ``t_new``)."""
        gate = self.resync[kind]
        t = t_new if arrival is None else arrival
        if arrival is not None and ahead > tolerance:
            self.count(kind + "_future")
            gate.refused(t)
            return False
        if not newer:
            if not gate.refused(t):
                self.count(kind + "_out_of_order")
                return False
            self.count(kind + "_resync")
            self.warn("mpc: every %s refused as out of order for %.2f s: taking the newest as the new baseline"
                      % (kind, gate.after))
        gate.accepted()
        return True

    def on_state(self, st, now=None):
        """A UAV prediction that arrived at ``now`` [s edge] (None: not checked against it). Returns
        True if kept (finite, active, made not after its arrival, newer than the last one)."""
        if not st.active:
            self.count("state_inactive")
            return False
        vals = (st.tau, st.measurement_stamp, st.measurement_received, st.made_at, st.clock_offset, st.yaw)
        d_ok = st.disturbance is None or (len(st.disturbance) == 3 and np.all(np.isfinite(st.disturbance)))
        if len(st.x) != NX or not (np.all(np.isfinite(st.x)) and all(math.isfinite(v) for v in vals)) \
                or st.tau < 0 or not d_ok:
            self.count("state_invalid")
            return False
        last = self.state
        newer = last is None or st.measurement_stamp > last.measurement_stamp or st.made_at > last.made_at
        ahead = st.made_at - now if now is not None else 0.0
        if not self._timely("state", st.made_at, newer, ahead, self.cfg.state_future_tolerance, now):
            return False
        self.state = st
        return True

    def on_obstacle(self, ob, now=None):
        """One obstacle's prediction (a StateInput, the single-obstacle topic) that arrived at
        ``now``: the set of one obstacle (id 0, no uncertainty) of :meth:`on_obstacles`; an
        inactive one replaces the last (the obstacle is gone)."""
        if not math.isfinite(ob.made_at) or (ob.active and not (len(ob.x) >= 6 and np.all(np.isfinite(ob.x[:6])))):
            self.count("obstacle_invalid")
            self.obstacle = self.obstacles = None
            return False
        one = ObstacleSet(ob.made_at, (ObstacleInput(0, np.asarray(ob.x[:6], dtype=float), 0.0, 0.0, bool(ob.active)),))
        if not self.on_obstacles(one, now):
            return False
        self.obstacle = ob
        return True

    def on_obstacles(self, obs, now=None):
        """The obstacles' predictions (an ObstacleSet, PredictedObstacles) that arrived at ``now``:
        they replace the last set (an obstacle not in it is gone). An active obstacle with a
        non-finite state or uncertainty is dropped from it (``obstacle_invalid``), the others kept."""
        if not math.isfinite(obs.made_at):
            self.count("obstacle_invalid")
            self.obstacles = None
            return False
        kept = []
        for ob in obs.obstacles:
            if ob.active and not (len(ob.x) >= 6 and np.all(np.isfinite(ob.x[:6]))
                                  and all(math.isfinite(v) and v >= 0 for v in (ob.position_sigma, ob.velocity_sigma))):
                self.count("obstacle_invalid")
                continue
            kept.append(ob)
        newer = self.obstacles is None or obs.made_at >= self.obstacles.made_at
        ahead = obs.made_at - now if now is not None else 0.0
        if not self._timely("obstacle", obs.made_at, newer, ahead, self.cfg.state_future_tolerance, now):
            return False
        self.obstacles = ObstacleSet(obs.made_at, tuple(kept))
        return True

    def on_reference(self, ref, now=None):
        """A reference that arrived at ``now`` [s edge] (None: not checked against it). Returns True
        if kept (finite, points[0] not due more than reference_future_tolerance after its arrival,
        newer than the last one)."""
        P = np.asarray(ref.positions, dtype=float)
        ok = (P.ndim == 2 and P.shape[0] >= 2 and P.shape[1] == 3 and ref.dt > 0 and math.isfinite(ref.stamp)
              and all(np.asarray(a, dtype=float).shape == P.shape and np.all(np.isfinite(a))
                      for a in (ref.positions, ref.velocities, ref.accelerations)))
        if not ok:
            self.count("reference_invalid")
            return False
        newer = self.reference is None or ref.stamp > self.reference.stamp
        ahead = ref.stamp - now if now is not None else 0.0
        if not self._timely("reference", ref.stamp, newer, ahead, self.cfg.reference_future_tolerance, now):
            return False
        self.reference = ref
        return True

    # --- one step ---------------------------------------------------------------------------
    def state_time(self, st):
        """T_x: edge time the predicted state refers to (module docstring)."""
        d_up, d_max = self.cfg.uplink_delay, self.cfg.max_clock_offset
        if d_up < 0 and st.clock_synced:
            self.count("clock_offset_used")
            d_up = st.measurement_received - (st.measurement_stamp - st.clock_offset)
            if not 0.0 <= d_up <= d_max:
                self.count("uplink_delay_implausible")
                d_up = min(max(d_up, 0.0), d_max)
        elif d_up < 0:
            d_up = st.measurement_received - st.measurement_stamp
            if not 0.0 <= d_up <= d_max:
                self.count("clock_unsynced")
                d_up = 0.0
        return st.measurement_received + st.tau - d_up

    def prepare(self, now):
        """(MpcRequest or None, info dict). None with info['send'] False: send nothing yet;
        None with info['send'] True: send the fallback (:meth:`finish` with result None).
        info: reason, tau, reference_offset (the edge time the state refers to minus the
        reference's stamp), send, tag (step number, ``now``: what :meth:`late_answer` takes back
        with a late answer to this step's request)."""
        self.count("steps")
        self.step_number += 1
        self.now, self.fresh, self.cause = now, False, ""
        info = {"reason": "", "tau": 0.0, "reference_offset": 0.0, "send": True, "tag": (self.step_number, now)}
        if self.state is None or self.reference is None:
            info.update(reason="no_state" if self.state is None else "no_reference", send=self.u_prev is not None)
            self.count(info["reason"])
            self.cause = info["reason"]
            return None, info
        st, ref, c = self.state, self.reference, self.nmpc
        info["tau"] = st.tau
        age = now - st.made_at           # (a state made in the future, taken without an arrival check: not fresh)
        if age > self.cfg.state_max_age or -age > self.cfg.state_future_tolerance:
            self.count("state_stale")
            info["reason"] = self.cause = "state_stale"
            return None, info
        t_x = self.state_time(st)
        offset = t_x - ref.stamp
        info["reference_offset"] = offset
        if now - ref.stamp > self.cfg.reference_max_age:
            self.count("reference_stale")
        pos, vel, acc, n_ext, n_clamp = sample_reference(ref, offset, c.Ts, c.horizon + 1, self.cfg.max_extrapolation)
        if n_ext:
            self.count("reference_extrapolated")
        if n_clamp:
            self.count("reference_clamped")
        self.compensated = st.predictor != "none"
        req = MpcRequest(x0=np.asarray(st.x, dtype=float), ref_pos=pos, ref_vel=vel, ref_acc=acc,
                         u_prev=self.u_prev, compensated=self.compensated, seq=self.seq + 1,
                         time_budget=self.cfg.time_budget, disturbance=self.disturbance())
        obs = self.obstacles
        if obs is None or not any(ob.active for ob in obs.obstacles):
            self.count("obstacle_absent")
        elif now - obs.made_at > self.cfg.obstacle_max_age:
            self.count("obstacle_stale")
        else:   # the K nearest to the drone's predicted path, with their margins (obstacle_selection)
            req.obstacles, left_out = select(obs.obstacles, req.x0, self.predicted, c, self.cfg)
            if left_out:
                self.count("obstacles_over_capacity", left_out)
        self.fresh = True
        return req, info

    def disturbance(self):
        """d of the latest state (zeros before one, or when it carries none) [m/s^2]."""
        st = self.state
        if st is None or st.disturbance is None:
            return np.zeros(3)
        return np.asarray(st.disturbance, dtype=float)

    def finish(self, result, failure=""):
        """The command for this step (the one :meth:`prepare` opened) from the optimizer's
        MpcResult (None: no answer; ``failure`` names the counter to bump, "" when prepare
        already counted the reason).

        The one fallback: without a solved, finite answer the last solved plan is shifted on,
        then hover. Returns an MpcOutput (u ndarray(3), mode, seq, health): u finite and inside
        the bounds and the rate bounds around the last command whatever ``result`` holds;
        health OPTIMAL (solved on this step's fresh state), DEGRADED (the shifted plan, at most
        ``blind_after`` old, fresh state) or BLIND (anything else); :attr:`plan_age` is the age
        of the plan behind it. Until the optimizer has produced a first solved command nothing
        is sent: all None, counted as ``not_started``.
        """
        u, failure = self._solved_input(result, failure)
        if failure:
            self.count(failure)
        if u is None:
            self.cause = failure or self.cause or "fallback"
        if self.u_prev is None and u is None:
            self.count("not_started")
            return MpcOutput(None, None, None, None)
        hover = None                    # only when needed (a step that solves never does, after the first)
        if self.u_prev is None or u is None:
            hover = self.model.hover_input(self.disturbance())
        u_prev = self.u_prev if self.u_prev is not None else hover
        if u is not None:
            mode = MODE_OPTIMAL if self.compensated else MODE_UNCOMPENSATED
            u = clip_command(u, u_prev, self.nmpc)
            self.predicted = self._keep_plan(result, self.step_number)
            self.plan_stamp, self.plan_step, self.plan_age = self.now, self.step_number, 0.0
            health = HEALTH_OPTIMAL if self.fresh else HEALTH_BLIND
        else:
            late = self.plan.late
            u, mode, self.predicted = fallback_command(self.plan, u_prev, hover, self.nmpc, self.step_number)
            if late and mode == MODE_SHIFTED:
                self.count("late_answer_used")
            known = self.plan_stamp is not None and self.now is not None
            self.plan_age = self.now - self.plan_stamp if known else math.inf
            recent = mode == MODE_SHIFTED and self.plan_age <= self.cfg.blind_after
            health = HEALTH_DEGRADED if self.fresh and recent else HEALTH_BLIND
        self.count("mode_" + MODE_NAMES[mode])
        self.count("health_" + HEALTH_NAMES[health])
        self.u_prev = u
        self.seq += 1
        self.count("sent")
        self.yaw_rate_sent = self.yaw_rate()
        return MpcOutput(u, mode, self.seq, health)

    def yaw_rate(self):
        """The yaw hold's rate [rad/s, ENU] for this step: toward ``yaw_setpoint`` from the state's
        measured yaw when the step's state is fresh, else 0 (the firmware holds its heading)."""
        c = self.cfg
        if not self.fresh or self.state is None:
            return 0.0
        return yaw_rate_command(self.state.yaw, c.yaw_setpoint, c.yaw_gain, c.yaw_rate_max)

    @staticmethod
    def _solved_input(result, failure):
        """(the answer's input or None, the failure to count): an unsolved answer counts as
        ``optimizer_unsolved``, a solved one with a malformed input as ``optimizer_failure``."""
        if result is None:
            return None, failure
        if not result.solved:
            return None, failure or "optimizer_unsolved"
        u = None if result.u is None else np.asarray(result.u, dtype=float).reshape(-1)
        if u is None or u.shape != (NU,) or not np.all(np.isfinite(u)):
            return None, "optimizer_failure"
        return u, failure

    def _keep_plan(self, result, step, late=False):
        """Store a solved answer's plan, solved for step number ``step``, for the fallback
        (positions zero when it sent none); a solved answer without a plan leaves none, so a later
        fallback is hover, never a plan that has fallen out of step with the commands sent since.
        Returns its predicted positions (K, 3) or None."""
        pos = result.predicted_positions
        predicted = None if pos is None else np.asarray(pos, dtype=float).reshape(-1, 3)
        if result.u_plan is not None and len(result.u_plan):
            plan = np.asarray(result.u_plan, dtype=float).reshape(-1, NU)
            X = np.zeros((plan.shape[0] + 1, 3)) if predicted is None else predicted
            self.plan.set(plan, X, step, late)
        else:
            self.plan = Plan()
        return predicted

    def late_answer(self, result, tag):
        """An optimizer answer (MpcResult) that came after its step's deadline, to the request of
        the step ``tag`` = (step number, stamp) (:meth:`prepare`'s ``info["tag"]``): kept as the
        plan the fallback shifts from when it is solved with a plan and newer than the plan held.
        Returns True if kept. Call it before the next :meth:`prepare` (or between prepare and
        finish): the step that finds it shifts from it at once."""
        step, stamp = tag
        u, _ = self._solved_input(result, "")
        if u is None or result.u_plan is None or not len(result.u_plan) \
                or not np.all(np.isfinite(np.asarray(result.u_plan, dtype=float))):
            self.count("late_answer_unusable")
            return False
        if self.plan_step is not None and step <= self.plan_step:
            self.count("late_answer_superseded")
            return False
        self._keep_plan(result, step, late=True)
        self.plan_stamp, self.plan_step = stamp, step
        self.count("late_answer_adopted")
        return True

    def end_step(self, started, ended):
        """Deadline accounting: True (and counted) if the step took longer than its period."""
        missed = (ended - started) > self.nmpc.Ts
        if missed:
            self.count("deadline_missed")
        return missed
