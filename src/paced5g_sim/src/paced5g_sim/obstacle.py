"""Balls thrown on a schedule, under gravity only (paper eq. 13: no drag). ROS-free.

Each throw has a launch time, a start position (absolute, or relative to the UAV at launch)
and either a launch velocity or an aim: a point, or where the UAV will be ``lead_time`` seconds
after launch (its position extrapolated at constant velocity, at constant acceleration, or not
at all), optionally moved ``side`` metres to the left of the ball's horizontal travel (a near
miss on purpose: the drone must not dodge into it). The flight is evaluated in closed form,
p(t) = p0 + v0 (t - t0) + g (t - t0)^2 / 2, so it is exact at any rate. A ball is inactive
before its first launch and once its centre is below the floor; a later throw of the same
ball launches it again (the paper's scenario 2 throws twice). Several balls (``Throw.ball``,
0, 1, ...) fly at once: two throws with the same ``t`` and different balls are a pair.
"""
import math
from dataclasses import dataclass


@dataclass
class Throw:
    t: float                      # launch time [s] (scenario time)
    start: tuple                  # start position [m], world or relative to the UAV
    start_relative: bool = False  # start is an offset from the UAV's position at launch
    velocity: tuple = None        # launch velocity [m/s], or None to aim
    aim_point: tuple = None       # fixed aim point [m]; None with aim_uav: the UAV
    aim_uav: bool = False         # aim at the UAV's position extrapolated by lead_time
    aim_offset: tuple = (0.0, 0.0, 0.0)  # added to the aim point [m] (a near miss on purpose)
    lead_time: float = 0.8        # time from launch to the aim point [s]
    aim_side: float = 0.0         # aim moved this far to the left of the ball's horizontal travel [m]
    predict: str = "velocity"     # aim_uav: extrapolate the UAV at constant "velocity", "acceleration", or "none"
    ball: int = 0                 # which ball (0, 1, ...); its odometry child_frame_id is obstacle_<ball>

    @classmethod
    def from_dict(cls, d):
        """Parse one entry of a scenario's ``obstacle.throws`` list (see config/scenarios)."""
        d = dict(d)
        try:
            t = float(d.pop("t"))
        except KeyError:
            raise ValueError("throw needs a launch time 't': %r" % (d,)) from None
        kw = {"t": t}
        if "ball" in d:
            kw["ball"] = int(d.pop("ball"))
            if kw["ball"] < 0:
                raise ValueError("throw at t=%g: ball must be >= 0" % t)
        if "start" in d:
            kw["start"] = vec3(d.pop("start"), "start")
        elif "start_from_uav" in d:
            kw["start"] = vec3(d.pop("start_from_uav"), "start_from_uav")
            kw["start_relative"] = True
        else:
            raise ValueError("throw at t=%g needs 'start' or 'start_from_uav'" % t)
        if "velocity" in d:
            kw["velocity"] = vec3(d.pop("velocity"), "velocity")
        elif "aim" in d:
            aim = dict(d.pop("aim"))
            kw["lead_time"] = float(aim.pop("lead_time", 0.8))
            kw["aim_offset"] = vec3(aim.pop("offset", (0.0, 0.0, 0.0)), "aim.offset")
            kw["aim_side"] = float(aim.pop("side", 0.0))
            kw["predict"] = str(aim.pop("predict", "velocity"))
            if kw["predict"] not in PREDICTS:
                raise ValueError("throw at t=%g: aim.predict must be one of %s" % (t, PREDICTS))
            target = aim.pop("target", "uav")
            if target == "uav":
                kw["aim_uav"] = True
            else:
                kw["aim_point"] = vec3(target, "aim.target")
            if aim:
                raise ValueError("throw at t=%g: unknown aim key(s) %s" % (t, sorted(aim)))
            if not kw["lead_time"] > 0:
                raise ValueError("throw at t=%g: aim.lead_time must be > 0" % t)
        else:
            raise ValueError("throw at t=%g needs 'velocity' or 'aim'" % t)
        if d:
            raise ValueError("throw at t=%g: unknown key(s) %s" % (t, sorted(d)))
        return cls(**kw)


PREDICTS = ("velocity", "acceleration", "none")


def vec3(v, what):
    try:
        out = tuple(float(c) for c in v)
    except TypeError:
        raise ValueError("%s must be a list of 3 numbers, got %r" % (what, v)) from None
    if len(out) != 3 or not all(math.isfinite(c) for c in out):
        raise ValueError("%s must be 3 finite numbers, got %r" % (what, v))
    return out


def launch_velocity(p0, target, lead_time, gravity=9.81):
    """v0 that takes a ball from p0 through ``target`` after ``lead_time`` seconds."""
    T = lead_time
    return ((target[0] - p0[0]) / T, (target[1] - p0[1]) / T, (target[2] - p0[2] + 0.5 * gravity * T * T) / T)


def side_shift(p0, target, side):
    """``target`` moved ``side`` metres to the left of the horizontal line from ``p0`` to it
    (right for side < 0); a vertical throw has no side and is left as it is."""
    hx, hy = target[0] - p0[0], target[1] - p0[1]
    n = math.hypot(hx, hy)
    if side == 0.0 or n < 1e-9:
        return tuple(target)
    return (target[0] - side * hy / n, target[1] + side * hx / n, target[2])


def aim_target(th, p0, uav_position, uav_velocity, uav_acceleration):
    """The point throw ``th`` (launched from ``p0``) passes through ``lead_time`` after launch."""
    if th.aim_uav:
        T = th.lead_time
        k_v = 0.0 if th.predict == "none" else T
        k_a = 0.5 * T * T if th.predict == "acceleration" else 0.0
        target = tuple(p + k_v * v + k_a * a for p, v, a in zip(uav_position, uav_velocity, uav_acceleration))
    else:
        target = th.aim_point
    target = tuple(a + o for a, o in zip(target, th.aim_offset))
    return side_shift(p0, target, th.aim_side)


class Ball:
    """The thrown obstacle's true state."""

    def __init__(self, throws, floor_z=0.0, gravity=9.81, radius=0.05):
        self.throws = sorted(throws, key=lambda th: th.t)
        self.floor_z = float(floor_z)
        self.g = float(gravity)
        self.radius = float(radius)
        self._next = 0
        self.active = False
        self.launches = 0
        self.t0 = None
        self.p0 = (0.0, 0.0, 0.0)
        self.v0 = (0.0, 0.0, 0.0)
        self.position = (0.0, 0.0, 0.0)
        self.velocity = (0.0, 0.0, 0.0)

    def launch(self, t, p0, v0):
        self.t0, self.p0, self.v0 = float(t), tuple(p0), tuple(v0)
        self.active = True
        self.launches += 1
        self.position, self.velocity = self.p0, self.v0

    def update(self, t, uav_position=(0.0, 0.0, 0.0), uav_velocity=(0.0, 0.0, 0.0),
               uav_acceleration=(0.0, 0.0, 0.0)):
        """Advance to time ``t`` [s]: launch any throw that is due, then evaluate the flight."""
        while self._next < len(self.throws) and self.throws[self._next].t <= t + 1e-9:
            th = self.throws[self._next]
            self._next += 1
            p0 = th.start
            if th.start_relative:
                p0 = tuple(u + o for u, o in zip(uav_position, th.start))
            v0 = th.velocity
            if v0 is None:
                target = aim_target(th, p0, uav_position, uav_velocity, uav_acceleration)
                v0 = launch_velocity(p0, target, th.lead_time, self.g)
            self.launch(th.t, p0, v0)
        if not self.active:
            return
        tau = t - self.t0
        p0, v0 = self.p0, self.v0
        z = p0[2] + v0[2] * tau - 0.5 * self.g * tau * tau
        self.position = (p0[0] + v0[0] * tau, p0[1] + v0[1] * tau, z)
        self.velocity = (v0[0], v0[1], v0[2] - self.g * tau)
        if z < self.floor_z:
            self.active = False   # fell below the floor: gone (odometry marks it inactive)


def make_balls(throws, floor_z=0.0, gravity=9.81, radius=0.05, count=None):
    """One Ball per index 0 .. max(throw.ball) (at least ``count``, at least one), each with its
    own throws: ball i is the simulator's ``obstacle_<i>``."""
    n = max([1 if count is None else int(count)] + [th.ball + 1 for th in throws])
    return [Ball([th for th in throws if th.ball == i], floor_z, gravity, radius) for i in range(n)]
