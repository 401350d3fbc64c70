"""Reference trajectories for the MPC, as functions of time (ROS-free).

A shape maps time since mission start t [s] to (position, velocity, acceleration) in the world
frame (ENU, metres). The trajectory generator samples it over the MPC horizon.
"""
import math

import numpy as np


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


class Hover:
    """A fixed point."""

    def __init__(self, position=(0.0, 1.0, 0.8)):
        self.p = np.asarray(position, dtype=float)

    def __call__(self, t):
        return self.p.copy(), np.zeros(3), np.zeros(3)


def make_shape(cfg):
    """Build a shape from a config dict ``{"shape": name, ...}`` (see config/trajectory.yaml)."""
    name = cfg.get("shape", "circle")
    z = float(cfg.get("z", 0.8))
    center = tuple(cfg.get("center", (0.0, 0.0)))
    radius = float(cfg.get("radius", 1.0))
    if name == "circle":
        return Circle(radius, 30.0 / 600.0, center, z)
    if name == "fast_circle":
        return Circle(radius, float(cfg.get("speed", 0.5)) / radius, center, z)
    if name == "hover":
        return Hover(cfg.get("position", (center[0], center[1] + radius, z)))
    raise ValueError("unknown trajectory shape %r" % (name,))


def sample_horizon(shape, t0, dt, n):
    """Sample ``n + 1`` reference points at t0, t0 + dt, ... Returns three (n+1, 3) arrays."""
    pts = [shape(t0 + i * dt) for i in range(n + 1)]
    return tuple(np.array([pt[k] for pt in pts]) for k in range(3))
