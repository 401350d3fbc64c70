"""Reference trajectories for the MPC, as functions of time (ROS-free).

A shape maps time since mission start t [s] to (position, velocity, acceleration) in the world
frame (ENU, metres). The trajectory generator samples it over the MPC horizon.

Shapes (``make_shape``): ``circle`` (the paper's), ``fast_circle`` (1 m at 0.5 m/s, the
demanding case), ``hover``, ``figure_eight``, ``waypoints`` (a list in the config or a CSV
file). ``hold`` > 0 holds the shape's first point for that many seconds first (take-off).
The settings are a paced5g_control.params.TrajectoryConfig; the sample time and the number of
points come from the NMPC (``nmpc.Ts``, ``nmpc.horizon``), see nodes/trajectory_generator.
"""
import csv
import math

import numpy as np

from paced5g_control.params import TrajectoryConfig, typed


class Circle:
    """Horizontal circle x = cx + r sin(w t), y = cy + r cos(w t), z = z0.

    The paper's reference is x = sin(k/600), y = cos(k/600), z = 0.8 with k the 30 Hz sample
    index, i.e. w = 30/600 = 0.05 rad/s (0.05 m/s on a 1 m circle).
    """

    def __init__(self, radius=1.0, omega=0.05, center=(0.0, 0.0), z=0.8):
        self.r = float(radius)
        self.w = float(omega)
        self.cx, self.cy = float(center[0]), float(center[1])
        self.z = float(z)

    def __call__(self, t):
        s, c = math.sin(self.w * t), math.cos(self.w * t)
        r, w = self.r, self.w
        p = np.array([self.cx + r * s, self.cy + r * c, self.z])
        v = np.array([r * w * c, -r * w * s, 0.0])
        a = np.array([-r * w * w * s, -r * w * w * c, 0.0])
        return p, v, a

    def sample(self, t):
        """:meth:`__call__` at every time of the array ``t``: three (len(t), 3) arrays."""
        s, c = np.sin(self.w * t), np.cos(self.w * t)
        r, w = self.r, self.w
        z = np.zeros_like(s)
        return (np.stack([self.cx + r * s, self.cy + r * c, z + self.z], axis=1),
                np.stack([r * w * c, -r * w * s, z], axis=1), np.stack([-r * w * w * s, -r * w * w * c, z], axis=1))


class FigureEight:
    """Lemniscate of Gerono: x = cx + r sin(w t), y = cy + (r/2) sin(2 w t), z = z0.

    Each lobe is r wide; the speed r w (cos^2(w t) + cos^2(2 w t))^(1/2) lies in
    [sqrt(7)/4 r w, sqrt(2) r w] (fastest at the crossing).
    """

    def __init__(self, radius=1.0, omega=0.5, center=(0.0, 0.0), z=0.8):
        self.r, self.w = float(radius), float(omega)
        self.cx, self.cy, self.z = float(center[0]), float(center[1]), float(z)

    def __call__(self, t):
        r, w = self.r, self.w
        s1, c1 = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        p = np.array([self.cx + r * s1, self.cy + 0.5 * r * s2, self.z])
        v = np.array([r * w * c1, r * w * c2, 0.0])
        a = np.array([-r * w * w * s1, -2.0 * r * w * w * s2, 0.0])
        return p, v, a

    def sample(self, t):
        """:meth:`__call__` at every time of the array ``t``: three (len(t), 3) arrays."""
        r, w = self.r, self.w
        s1, c1 = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)
        z = np.zeros_like(s1)
        return (np.stack([self.cx + r * s1, self.cy + 0.5 * r * s2, z + self.z], axis=1),
                np.stack([r * w * c1, r * w * c2, z], axis=1), np.stack([-r * w * w * s1, -2.0 * r * w * w * s2, z], axis=1))


class Hover:
    """A fixed point."""

    def __init__(self, position=(0.0, 1.0, 0.8)):
        self.p = np.asarray(position, dtype=float)

    def __call__(self, t):
        return self.p.copy(), np.zeros(3), np.zeros(3)

    def sample(self, t):
        n = len(t)
        return np.tile(self.p, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3))


class Waypoints:
    """Timed waypoints (t, x, y, z), joined by cubic Hermite segments (C1: continuous velocity).

    Knot velocities are finite differences of the neighbours (zero at the first and last
    point), so the path passes every waypoint at its time; before the first time the first
    point is held, after the last the last one (``loop``: the sequence repeats instead, the
    last point should then equal the first).
    """

    def __init__(self, points, loop=False):
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 4 or pts.shape[0] < 2:
            raise ValueError("waypoints need at least two rows of (t, x, y, z), got shape %r" % (pts.shape,))
        if not np.all(np.isfinite(pts)) or np.any(np.diff(pts[:, 0]) <= 0):
            raise ValueError("waypoint times must be finite and strictly increasing")
        self.t, self.p = pts[:, 0] - pts[0, 0], pts[:, 1:4]
        self.loop = bool(loop)
        v = np.zeros_like(self.p)
        v[1:-1] = (self.p[2:] - self.p[:-2]) / (self.t[2:] - self.t[:-2])[:, None]
        self.v = v

    def __call__(self, t):
        T = self.t[-1]
        if self.loop:
            t = t % T
        if t <= 0.0:
            return self.p[0].copy(), np.zeros(3), np.zeros(3)
        if t >= T:
            return self.p[-1].copy(), np.zeros(3), np.zeros(3)
        i = int(np.searchsorted(self.t, t, side="right")) - 1
        h = self.t[i + 1] - self.t[i]
        s = (t - self.t[i]) / h
        p0, p1, m0, m1 = self.p[i], self.p[i + 1], self.v[i] * h, self.v[i + 1] * h
        pos = (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1 + (s**3 - s**2) * m1
        vel = ((6 * s**2 - 6 * s) * p0 + (3 * s**2 - 4 * s + 1) * m0 + (-6 * s**2 + 6 * s) * p1 + (3 * s**2 - 2 * s) * m1) / h
        acc = ((12 * s - 6) * p0 + (6 * s - 4) * m0 + (-12 * s + 6) * p1 + (6 * s - 2) * m1) / (h * h)
        return pos, vel, acc

    def sample(self, t):
        """:meth:`__call__` at every time of the array ``t``, the same formulas per row."""
        t = np.asarray(t, dtype=float)
        T = self.t[-1]
        if self.loop:
            t = t % T
        n = len(t)
        pos, vel, acc = np.empty((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        before, after = t <= 0.0, t >= T
        pos[before], pos[after] = self.p[0], self.p[-1]
        mid = ~(before | after)
        if mid.any():
            tm = t[mid]
            i = np.searchsorted(self.t, tm, side="right") - 1
            h = (self.t[i + 1] - self.t[i])[:, None]
            s = ((tm - self.t[i]) / h[:, 0])[:, None]
            p0, p1, m0, m1 = self.p[i], self.p[i + 1], self.v[i] * h, self.v[i + 1] * h
            pos[mid] = (2 * s**3 - 3 * s**2 + 1) * p0 + (s**3 - 2 * s**2 + s) * m0 + (-2 * s**3 + 3 * s**2) * p1 \
                + (s**3 - s**2) * m1
            vel[mid] = ((6 * s**2 - 6 * s) * p0 + (3 * s**2 - 4 * s + 1) * m0 + (-6 * s**2 + 6 * s) * p1
                        + (3 * s**2 - 2 * s) * m1) / h
            acc[mid] = ((12 * s - 6) * p0 + (6 * s - 4) * m0 + (-12 * s + 6) * p1 + (6 * s - 2) * m1) / (h * h)
        return pos, vel, acc


class Hold:
    """``shape``'s first point (at rest) for ``hold`` seconds, then the shape from its start."""

    def __init__(self, shape, hold):
        self.shape, self.hold = shape, float(hold)

    def __call__(self, t):
        if t < self.hold:
            return self.shape(0.0)[0], np.zeros(3), np.zeros(3)
        return self.shape(t - self.hold)

    def sample(self, t):
        t = np.asarray(t, dtype=float)
        held = t < self.hold
        P, V, A = sample_shape(self.shape, np.where(held, self.hold, t) - self.hold)
        if held.any():
            P[held], V[held], A[held] = self.shape(0.0)[0], 0.0, 0.0
        return P, V, A


def load_waypoints_csv(path):
    """Rows ``t, x, y, z`` [s, m]; a header line and lines starting with '#' are skipped."""
    rows = []
    with open(path, newline="") as f:
        for row in csv.reader(f):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                rows.append([float(v) for v in row[:4]])
            except ValueError:
                if rows:   # only the first line may be a header
                    raise ValueError("%s: not a number in row %r" % (path, row)) from None
    return rows


def make_shape(cfg=None):
    """The shape a TrajectoryConfig (config/trajectory.yaml, or its mapping) describes."""
    c = typed(TrajectoryConfig, cfg)
    if c.shape == "circle":
        shape = Circle(c.radius, 30.0 / 600.0, c.center, c.z)
    elif c.shape == "fast_circle":
        shape = Circle(c.radius, c.speed / c.radius, c.center, c.z)
    elif c.shape == "figure_eight":
        shape = FigureEight(c.radius, c.speed / c.radius, c.center, c.z)
    elif c.shape == "hover":
        shape = Hover(c.position)
    else:  # waypoints (TrajectoryConfig.check knows no other shape)
        shape = Waypoints(load_waypoints_csv(c.file) if c.file else c.waypoints, c.loop)
    return Hold(shape, c.hold) if c.hold > 0.0 else shape


def sample_shape(shape, t):
    """``shape`` at every time of the array ``t``: (positions, velocities, accelerations), three
    (len(t), 3) arrays. The shapes here evaluate the whole array at once (their ``sample``: the
    generator samples 76 points every 33 ms, where one call per point cost ~5 us each); any
    other callable ``t -> (p, v, a)`` is called per point."""
    sample = getattr(shape, "sample", None)
    if sample is not None:
        return sample(np.asarray(t, dtype=float))
    pts = [shape(float(ti)) for ti in t]
    return tuple(np.array([pt[k] for pt in pts], dtype=float).reshape(-1, 3) for k in range(3))


def sample_horizon(shape, t0, dt, n):
    """Sample ``n + 1`` reference points at t0, t0 + dt, ... Returns three (n+1, 3) arrays."""
    return sample_shape(shape, t0 + np.arange(n + 1) * dt)
