"""Thrown balls as the edge knows them: one ballistic Kalman filter per ball, and the tracks' lives.

Why a filter: a mocap bridge gives positions only, and the velocity it differences from them is
worthless on a ball's first sample (0: the prediction 37-38 cm off) and noisy after (0.4-1.4 cm
at ~80 ms ahead, issue #17). A ball in flight is the best-known body there is: gravity is the
only force (paper eq. 13), so a filter on the positions alone, with the velocity unknown at the
start, knows the velocity to ~2 cm/s after three samples of 0.3 mm noise and ever better after.

The state is [p, v] (world, Z up). Without drag the three axes are independent with the same
noise, so each keeps its own 2x2 covariance on plain floats (no numpy: this runs per sample and
per prediction, at 100 Hz per ball; ~10x cheaper than 6x6 arrays). With quadratic drag
(``drag`` > 0: a = g - k |v| v) the filter is an EKF whose covariance keeps only the diagonal
of the drag Jacobian (-k (|v| + v_i^2 / |v|)) per axis: the cross-axis terms are second order for
the drags a ball sees (k |v| dt << 1).

A track is "tentative" from its first sample, "confirmed" the first time its prediction is known
within ``activation_sigma`` (then it may be active), and "ended" by floor contact (the measured
centre below floor + radius), a bounce (a run of ``gate_resync`` gated samples whose velocity
reversed a component by more than ``bounce_speed``), leaving the tracking volume, its source
marking it inactive, or no sample for the caller's max age. An ended track is reported once
(:meth:`ObstacleTracker.tracks`, then :meth:`ObstacleTracker.prune`) and forgotten; the next
sample of that id starts a new track unless it is itself at the floor or outside the volume.
A run of gated samples that is not a bounce restarts the filter from that run.
"""
import collections
import math
import re

from paced5g_control.params import ObstacleConfig, typed

TENTATIVE, CONFIRMED, ENDED = "tentative", "confirmed", "ended"

# ASCII digits, no leading zero, the whole string: "obstacle_007", "obstacle_\u0661" (an Arabic-Indic
# one) or "obstacle_1\n" must not alias ball 7 / 1 (REV)
_ID = re.compile(r"(?:obstacle(?:_(0|[1-9][0-9]{0,5}))?)?")


def obstacle_id(child_frame_id):
    """The ball's id from an odometry's child_frame_id: "obstacle_<i>" -> i, the legacy "obstacle"
    and an empty one (a bridge that sets none) -> 0; anything else -> None (not a ball: the caller
    drops and counts it)."""
    m = _ID.fullmatch(child_frame_id) if isinstance(child_frame_id, str) else None
    if m is None:
        return None
    return int(m.group(1)) if m.group(1) is not None else 0


class Track:
    """One ball's filter: mean p, v (lists of 3) at ``stamp`` [s source clock] and per axis the
    covariance (a, b, c) = (var p, cov p v, var v)."""

    def __init__(self, oid, stamp, position, arrival, cfg, gravity):
        self.id = oid
        self.cfg = cfg
        self.g = (0.0, 0.0, -float(gravity))
        self.state = TENTATIVE
        self.ended = None               # why it ended
        self.restart([(float(stamp), tuple(position))], arrival)

    def restart(self, samples, arrival):
        """Start the filter from ``samples`` [(stamp, position)], the first with v unknown."""
        stamp, z = samples[0]
        v0 = self.cfg.initial_velocity_sigma ** 2
        self.stamp, self.p, self.v = stamp, [float(c) for c in z], [0.0, 0.0, 0.0]
        self.P = [(self._r2(0.0, v0), 0.0, v0) for _ in range(3)]
        self.samples, self.gated = 1, []
        self.last_z = list(self.p)
        for s, z in samples[1:]:
            self.correct(*self.innovation(s, z))
            self.samples += 1
        self.arrival = float(arrival)

    # --- the model ----------------------------------------------------------------------------
    def propagate(self, p, v, P, dt):
        """(p, v, P) ``dt`` [s] later: exact free fall, or with drag RK2 steps of drag_max_step."""
        c = self.cfg
        q2 = c.acceleration_noise ** 2
        if c.drag <= 0.0 or dt <= 0.0:
            g = self.g
            p = [p[i] + v[i] * dt + 0.5 * g[i] * dt * dt for i in range(3)]
            v = [v[i] + g[i] * dt for i in range(3)]
            return p, v, [_grow(a, b, cc, dt, 1.0, q2) for a, b, cc in P]
        n = max(1, int(math.ceil(dt / c.drag_max_step - 1e-9)))
        h = dt / n
        for _ in range(n):
            a0 = self._accel(v)
            vm = [v[i] + 0.5 * h * a0[i] for i in range(3)]
            am = self._accel(vm)
            speed = math.sqrt(vm[0] * vm[0] + vm[1] * vm[1] + vm[2] * vm[2])
            P = [_grow(a, b, cc, h, 1.0 - h * c.drag * (speed + (vm[i] * vm[i] / speed if speed > 0 else 0.0)), q2)
                 for i, (a, b, cc) in enumerate(P)]
            p = [p[i] + h * vm[i] for i in range(3)]
            v = [v[i] + h * am[i] for i in range(3)]
        return p, v, P

    def _accel(self, v):
        k = self.cfg.drag * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        return [self.g[i] - k * v[i] for i in range(3)]

    def predict(self, tau):
        """The ball ``tau`` [s] after ``stamp``: (p, v, position_sigma, velocity_sigma), the sigmas
        the largest per-axis standard deviations [m, m/s]."""
        p, v, P = self.propagate(self.p, self.v, self.P, max(0.0, float(tau)))
        return p, v, math.sqrt(max(a for a, _, _ in P)), math.sqrt(max(cc for _, _, cc in P))

    def innovation(self, stamp, z):
        """Predict to ``stamp`` and compare with position ``z``: (stamp, z, p, v, P, y, S, nis)."""
        p, v, P = self.propagate(self.p, self.v, self.P, stamp - self.stamp)
        y = [z[i] - p[i] for i in range(3)]
        S = [P[i][0] + self._r2(v[i], P[i][2]) for i in range(3)]
        return stamp, z, p, v, P, y, S, sum(y[i] * y[i] / S[i] for i in range(3))

    def _r2(self, v, var_v):
        """One coordinate's measurement variance: the position noise plus the stamp's error times
        the speed along that axis (a bridge stamps at receipt: 0.5 ms of jitter on a 8 m/s ball is
        4 mm, 8x the position noise), with the speed's own uncertainty while it is not known."""
        c = self.cfg
        return c.measurement_noise ** 2 + c.stamp_noise ** 2 * (v * v + var_v)

    def correct(self, stamp, z, p, v, P, y, S, _nis):
        """Take the sample the innovation was made for."""
        out = []
        for i in range(3):
            a, b, cc = P[i]
            ka, kb = a / S[i], b / S[i]
            p[i] += ka * y[i]
            v[i] += kb * y[i]
            out.append((a - ka * a, b - ka * b, cc - kb * b))
        self.stamp, self.p, self.v, self.P = stamp, p, v, out
        self.last_z = list(z)


def _grow(a, b, c, h, f, q2):
    """One axis' covariance over ``h`` [s] with F = [[1, h], [0, f]] and white acceleration noise
    of intensity ``q2``: F P F' + Q."""
    return (a + 2.0 * h * b + h * h * c + q2 * h * h * h / 3.0, f * (b + h * c) + q2 * h * h / 2.0,
            f * f * c + q2 * h)


class ObstacleTracker:
    """Every ball's track, fed samples by id (counters: ``counters``, names without a prefix)."""

    def __init__(self, cfg=None, gravity=9.81):
        self.cfg = typed(ObstacleConfig, cfg)
        self.gravity = float(gravity)
        self._tracks = {}
        self.counters = collections.Counter()

    def tracks(self):
        """Every track, ended ones (not yet pruned) included, sorted by id."""
        return [self._tracks[k] for k in sorted(self._tracks)]

    def live(self):
        """How many tracks are tentative or confirmed."""
        return sum(1 for t in self._tracks.values() if t.state != ENDED)

    def prune(self):
        """Forget the ended tracks (after they were reported once)."""
        for k in [k for k, t in self._tracks.items() if t.state == ENDED]:
            del self._tracks[k]

    def forget(self, oid, why):
        """Drop ball ``oid``'s track unreported (counted ``forgotten_<why>``): its next sample
        starts a new one."""
        if self._tracks.pop(oid, None) is not None:
            self.counters["forgotten_" + why] += 1

    def _bound_ended(self):
        """Ended tracks wait for :meth:`prune` (a prediction) to be reported; while none comes (no
        UAV odometry) a source cycling ids would pile them up: beyond max_tracks of them, forget
        them unreported (counted ``ended_unreported``)."""
        ended = [k for k, t in self._tracks.items() if t.state == ENDED]
        if len(ended) >= self.cfg.max_tracks:
            for k in ended:
                del self._tracks[k]
            self.counters["ended_unreported"] += len(ended)

    def _end_condition(self, z):
        c = self.cfg
        if z[2] < c.floor + c.radius:
            return "floor"
        if not all(lo <= x <= hi for x, lo, hi in zip(z, c.volume_min, c.volume_max)):
            return "volume"
        return None

    def _end(self, tr, why):
        tr.state, tr.ended = ENDED, why
        self.counters["ended_" + why] += 1
        return "ended_" + why

    def update(self, oid, stamp, position, arrival, active=True):
        """One sample of ball ``oid`` (None: not a ball): measured ``position`` at ``stamp`` [s
        source clock], arrived at ``arrival`` [s edge]; ``active`` False: the source says it is
        gone. Returns what happened (also counted): "started", "accepted", "gated", "reinit",
        "ended_<why>", "inactive", "ignored" (a sample at an end condition, no track),
        "out_of_order" (not after the track's newest accepted sample), "non_finite",
        "dropped_id", "dropped_max_tracks"."""
        if oid is None:
            return self._count("dropped_id")
        tr = self._tracks.get(oid)
        if tr is not None and tr.state == ENDED:
            return self._count("ignored")        # reported "ended" first; the next sample may restart
        if not active:
            return self._end(tr, "inactive") if tr is not None else self._count("inactive")
        z = [float(c) for c in position]
        stamp = float(stamp)
        if not (math.isfinite(stamp) and all(math.isfinite(c) for c in z)):
            return self._count("non_finite")    # a NaN stamp would poison the filter for good
        why = self._end_condition(z)
        if tr is None:
            if why is not None:
                return self._count("ignored")
            if self.live() >= self.cfg.max_tracks:
                return self._count("dropped_max_tracks")
            self._bound_ended()
            self._tracks[oid] = Track(oid, stamp, z, arrival, self.cfg, self.gravity)
            return self._count("started")
        if stamp <= tr.stamp:
            return self._count("out_of_order")
        if tr.gated and stamp <= tr.gated[-1][0]:
            # a gated run must stay in time order (the bounce test divides by its last step, the
            # restart propagates through it: a negative step makes the covariance indefinite); one
            # that this sample predates is not a run of one motion: forget it, counted
            self.counters["gated_out_of_order"] += len(tr.gated)
            tr.gated = []
        if why is not None:
            return self._end(tr, why)
        inn = tr.innovation(stamp, z)
        if math.sqrt(inn[-1]) <= self.cfg.gate:
            tr.correct(*inn)
            tr.samples += 1
            tr.gated = []
            tr.arrival = float(arrival)
            return self._count("accepted")
        tr.gated.append((stamp, z))
        self.counters["gated"] += 1
        if len(tr.gated) < self.cfg.gate_resync:
            return "gated"
        if self._bounced(tr):
            return self._end(tr, "bounce")
        tr.restart(tr.gated, arrival)
        tr.state = TENTATIVE
        return self._count("reinit")

    def _bounced(self, tr):
        """The gated run's own velocity (its last two samples) has a component reversed against
        the filter's by more than bounce_speed."""
        (s0, z0), (s1, z1) = tr.gated[-2], tr.gated[-1]
        _, v, _, _ = tr.predict(s1 - tr.stamp)
        for i in range(3):
            vm = (z1[i] - z0[i]) / (s1 - s0)
            if vm * v[i] < 0.0 and abs(vm - v[i]) > self.cfg.bounce_speed:
                return True
        return False

    def expire(self, now, max_age):
        """End the tracks whose newest sample arrived more than ``max_age`` [s] before ``now``."""
        for tr in self._tracks.values():
            if tr.state != ENDED and float(now) - tr.arrival > max_age:
                self._end(tr, "stale")

    def active(self, tr, position, position_sigma):
        """Whether ``tr``, predicted at ``position`` [m] within ``position_sigma`` [m], is an obstacle
        to avoid; confirms a tentative track the first time it is known well enough. Not active:
        ended, its latest samples gated, known worse than activation_sigma, or predicted at the
        floor or out of the volume (it is there before a command made now lands)."""
        if tr.state == ENDED or tr.gated:
            return False
        if position_sigma > self.cfg.activation_sigma:
            return False
        tr.state = CONFIRMED
        if self._end_condition(position) is not None:
            self.counters["prediction_at_end"] += 1
            return False
        return True

    def _count(self, what):
        self.counters[what] += 1
        return what
