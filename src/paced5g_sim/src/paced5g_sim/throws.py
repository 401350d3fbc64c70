"""Random throws at a drone flying a known path, the reachability bound, and batch statistics
(ROS-free; bench_throws.py's core, unit-tested on its own).

A throw event is one ball, or two launched together (a pair), at a drone whose planned path
``path(t) -> position`` is known (the reference it tracks). Aims:

- ``predicted``: where the drone will be when the ball arrives (the path at launch + flight
  time), plus a small scatter;
- ``side``: that point moved sideways, to the left or right of the ball's horizontal travel, by
  0.1-0.35 m: a near miss the drone must not dodge into;
- ``current``: where the drone is at launch (what a naive thrower does; it misses by its
  speed x the flight time unless the drone comes back there);
- ``pair``: two balls at once from directions 60-180 deg apart, both at the predicted point or
  one of them to the side.

Reachability bound (:func:`escape_distance`, :func:`assess`): a drone holding its altitude can
accelerate sideways by at most ``a_lat = g tan(angle_max)`` (the NMPC's tilt limit). The ball
is known to the edge no earlier than its ``known_after``-th mocap sample has crossed the link
(``t_known = t_launch + (known_after - 1) / odom_rate + delay``, the whole closed-loop delay,
since the command that reacts must come back down), and would pass the undisturbed path at
``t_cpa`` at the distance ``d_miss``. Whatever the drone does in ``T = t_cpa - t_known`` it is at
most ``a_lat T^2 / 2`` from its path at ``t_cpa`` (starting from the path with its velocity), so
its distance to the ball there is at most ``d_miss + a_lat T^2 / 2``: a throw with that below
``r_d`` cannot be kept at ``r_d`` by any drone with this tilt limit (instant tilt, no attitude lag,
so the bound is generous to the drone). Such throws are "unavoidable" and counted apart. A pair
is unavoidable when either of its balls is (a pair whose balls are each avoidable alone counts
as avoidable, although escaping both may be harder). Vertical escape (climbing, dropping) is not
in the bound: the NMPC holds altitude except for what its cost trades.
"""
import math
import random
from dataclasses import dataclass, field

import numpy as np

from paced5g_sim.obstacle import Throw, launch_velocity, side_shift

KINDS = ("predicted", "side", "current", "pair")


@dataclass
class ThrowSampler:
    """The distribution of one random throw (every number a parameter, so a bench can state it)."""

    shares: tuple = (0.5, 0.2, 0.1, 0.2)   # predicted, side, current, pair (KINDS order)
    distance: tuple = (1.5, 3.5)           # horizontal launch distance from the aim point [m]
    height: tuple = (0.3, 1.8)             # launch height [m]
    flight_time: tuple = (0.45, 1.1)       # launch to the aim point [s] (sets the speed)
    scatter: float = 0.03                  # std of the aim's scatter per axis [m] (predicted, pair)
    side: tuple = (0.1, 0.35)              # |sideways offset| of a side aim [m]
    pair_separation: tuple = (60.0, 180.0)  # azimuth between the two balls of a pair [deg]
    pair_stagger: float = 0.15             # the second ball leaves up to this later [s]

    def check(self):
        if len(self.shares) != len(KINDS) or min(self.shares) < 0 or not sum(self.shares) > 0:
            raise ValueError("shares: %d non-negative numbers, not all 0" % len(KINDS))
        for name in ("distance", "height", "flight_time", "side", "pair_separation"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError("%s: need 0 <= low <= high, got %r" % (name, (lo, hi)))
        if not self.flight_time[0] > 0:
            raise ValueError("flight_time must be > 0")


@dataclass
class ThrowEvent:
    """One throw event: its balls as simulator Throws (absolute aim points), what was meant."""

    t: float                       # first launch [s]
    kind: str                      # KINDS
    throws: list                   # paced5g_sim.obstacle.Throw, aim_point set, ball 0 and 1
    aims: list = field(default_factory=list)   # per ball: the path point aimed at before any offset [m]

    def speeds(self, gravity=9.81):
        return [float(np.linalg.norm(launch_velocity(th.start, th.aim_point, th.lead_time, gravity)))
                for th in self.throws]


def _ball(rng, s, path, t, azimuth, kind, first_ball):
    """One ball launched at ``t`` from ``azimuth`` [rad] around its aim."""
    T = rng.uniform(*s.flight_time)
    planned = np.asarray(path(t if kind == "current" else t + T), dtype=float)
    target = planned + ([rng.gauss(0.0, s.scatter) for _ in range(3)] if kind in ("predicted", "pair") else 0.0)
    r = rng.uniform(*s.distance)
    start = (target[0] + r * math.cos(azimuth), target[1] + r * math.sin(azimuth), rng.uniform(*s.height))
    target = tuple(float(c) for c in target)
    if kind == "side":
        target = side_shift(start, target, rng.choice((-1.0, 1.0)) * rng.uniform(*s.side))
    return Throw(t=float(t), start=start, aim_point=target, lead_time=T, ball=first_ball), tuple(planned)


def sample_event(rng, sampler, path, t):
    """A random ThrowEvent launched at ``t`` at the drone flying ``path``."""
    kinds = rng.choices(KINDS, weights=sampler.shares)[0]
    az = rng.uniform(0.0, 2.0 * math.pi)
    if kinds != "pair":
        th, aim = _ball(rng, sampler, path, t, az, kinds, 0)
        return ThrowEvent(float(t), kinds, [th], [aim])
    th0, aim0 = _ball(rng, sampler, path, t, az, "predicted", 0)
    az1 = az + math.radians(rng.uniform(*sampler.pair_separation)) * rng.choice((-1.0, 1.0))
    kind1 = rng.choice(("predicted", "side"))
    th1, aim1 = _ball(rng, sampler, path, t + rng.uniform(0.0, sampler.pair_stagger), az1, kind1, 1)
    return ThrowEvent(float(t), "pair", [th0, th1], [aim0, aim1])


def schedule(seed, n, t_first, spacing, path, sampler=None, jitter=0.5):
    """``n`` events, the k-th launched at ``t_first + k spacing + U(0, jitter)`` [s]; seeded."""
    sampler = sampler or ThrowSampler()
    sampler.check()
    rng = random.Random(seed)
    return [sample_event(rng, sampler, path, t_first + k * spacing + rng.uniform(0.0, jitter)) for k in range(n)]


# --- the ball's flight and the reachability bound ------------------------------------------------
def ball_path(throw, times, gravity=9.81, floor_z=0.0):
    """(positions (K, 3), in_flight (K,)) of ``throw``'s ball at ``times``: the parabola until its
    centre reaches the floor, then resting where it landed (what a prediction is judged against)."""
    t = np.asarray(times, dtype=float)
    p0 = np.asarray(throw.start, dtype=float)
    v0 = np.asarray(launch_velocity(throw.start, throw.aim_point, throw.lead_time, gravity)
                    if throw.velocity is None else throw.velocity, dtype=float)
    t_land = landing_time(p0, v0, gravity, floor_z)
    s = np.clip(t - throw.t, 0.0, t_land)
    P = p0 + np.outer(s, v0)
    P[:, 2] -= 0.5 * gravity * s * s
    return P, (t >= throw.t) & (t - throw.t < t_land)


def landing_time(p0, v0, gravity=9.81, floor_z=0.0):
    """Time after launch at which the centre comes down to ``floor_z`` [s] (0 if it starts below)."""
    dz = p0[2] - floor_z
    if dz <= 0:
        return 0.0
    return (v0[2] + math.sqrt(v0[2] * v0[2] + 2.0 * gravity * dz)) / gravity


@dataclass
class Reach:
    """What the bound says about one ball."""

    d_miss: float         # closest approach to the undisturbed path [m]
    t_cpa: float          # when [s]
    t_known: float        # when the edge could first react, the command back on the drone [s]
    escape: float         # the most any drone with the tilt limit gets away from its path by t_cpa [m]
    avoidable: bool       # d_miss + escape >= r_d


def escape_distance(T, a_lat):
    """a_lat T^2 / 2 for T > 0, else 0 [m]."""
    return 0.5 * a_lat * T * T if T > 0 else 0.0


def lateral_acceleration(angle_max, gravity=9.81):
    """The largest sideways acceleration at constant altitude with tilt <= angle_max [m/s^2]."""
    return gravity * math.tan(angle_max)


def assess(throw, path, r_d, a_lat, delay, odom_rate=100.0, known_after=3, gravity=9.81, floor_z=0.0, step=0.002):
    """The Reach of one ball thrown at a drone on ``path``, for closed-loop ``delay`` [s]."""
    p0 = np.asarray(throw.start, dtype=float)
    v0 = np.asarray(launch_velocity(throw.start, throw.aim_point, throw.lead_time, gravity)
                    if throw.velocity is None else throw.velocity, dtype=float)
    t_land = landing_time(p0, v0, gravity, floor_z)
    times = throw.t + np.arange(0.0, t_land + step, step)
    P, live = ball_path(throw, times, gravity, floor_z)
    ref = np.array([path(t) for t in times], dtype=float).reshape(-1, 3)
    d = np.linalg.norm(P - ref, axis=1)
    d[~live] = np.inf
    i = int(np.argmin(d))
    first_sample = math.ceil(throw.t * odom_rate - 1e-9) / odom_rate
    t_known = first_sample + (known_after - 1) / odom_rate + delay
    esc = escape_distance(times[i] - t_known, a_lat)
    return Reach(float(d[i]), float(times[i]), float(t_known), float(esc), bool(d[i] + esc >= r_d))


# --- statistics --------------------------------------------------------------------------------
def percentiles(x, qs=(50, 95)):
    """{"p50": ..} of x (NaN for an empty x), plus "min", "max", "n"."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    out = {"n": int(x.size)}
    for q in qs:
        out["p%g" % q] = float(np.percentile(x, q)) if x.size else math.nan
    out["min"] = float(x.min()) if x.size else math.nan
    out["max"] = float(x.max()) if x.size else math.nan
    return out


def kept_share(closest, bound):
    """Share of throws whose closest approach is >= ``bound`` (NaN without throws)."""
    c = np.asarray(closest, dtype=float)
    return float(np.mean(c >= bound)) if c.size else math.nan


def recovery_time(t, error, t_from, t_until, tol=0.10, hold=0.0):
    """Seconds from ``t_from`` until ``error`` falls below ``tol`` and stays there until
    ``t_until`` (the next throw, or the end); None when it does not. ``t``, ``error``: the tracking
    error's samples. ``hold``: it must stay below at least this long [s] (no last-sample recovery)."""
    t, e = np.asarray(t, dtype=float), np.asarray(error, dtype=float)
    m = (t >= t_from) & (t <= t_until)
    if not np.any(m):
        return None
    tt, ee = t[m], e[m]
    bad = np.nonzero(~(ee < tol))[0]
    if bad.size == 0:
        return 0.0
    if bad[-1] + 1 >= tt.size:
        return None
    t_ok = tt[bad[-1] + 1]
    if tt[-1] - t_ok < hold:
        return None
    return float(t_ok - t_from)


def summary(rows, r_s, r_d):
    """Batch statistics over per-throw rows ({"closest", "avoidable", "recovery", ...})."""
    av = [r for r in rows if r["avoidable"]]
    un = [r for r in rows if not r["avoidable"]]
    out = {"throws": len(rows), "avoidable": len(av), "unavoidable": len(un),
           "pairs": sum(1 for r in rows if r.get("kind") == "pair")}
    for name, sel in (("avoidable", av), ("unavoidable", un), ("all", rows)):
        c = [r["closest"] for r in sel]
        out[name + "_kept_r_d"] = kept_share(c, r_d)
        out[name + "_kept_r_s_r_d"] = kept_share(c, r_s + r_d)
        out[name + "_closest"] = percentiles(c, (1, 5, 50))
    rec = [r["recovery"] for r in rows]
    out["recovery"] = percentiles([x for x in rec if x is not None], (50, 95))
    out["not_recovered"] = sum(1 for x in rec if x is None)
    return out
