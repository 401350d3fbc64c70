"""Scenario files (config/scenarios/*.yaml): where the UAV starts and what is thrown at it.

A scenario is a plain mapping (the launch file loads it into ``crazyflie_sim/scenario``):

    name: scenario2
    description: free text
    floor_z: 0.0                    # [m]
    time_origin: first_thrust       # scenario t = 0 at the first thrust reaching the motors
                                    # (take-off), or "start" (simulator start)
    uav:
      start: [0.0, 1.0, 0.0]        # [m]; on the floor unless held_until_thrust
      yaw: 0.0                      # [rad]
      held_until_thrust: false      # true: held in place (as by hand) until motors spin up
    obstacle:
      radius: 0.1                   # [m] (for hit counting only)
      throws:                       # see paced5g_sim.obstacle.Throw.from_dict
        - {t: 8.0, start: [1.2, -2.6, 1.0], aim: {target: uav, lead_time: 0.8}}
"""
import math
from dataclasses import dataclass, field

import yaml

from paced5g_sim import paths
from paced5g_sim.obstacle import Throw, vec3

TIME_ORIGINS = ("first_thrust", "start")


@dataclass
class Scenario:
    name: str = "unnamed"
    description: str = ""
    floor_z: float = 0.0
    time_origin: str = "first_thrust"
    start: tuple = (0.0, 1.0, 0.0)
    yaw: float = 0.0
    held_until_thrust: bool = False
    obstacle_radius: float = 0.1
    throws: list = field(default_factory=list)

    @classmethod
    def from_dict(cls, d):
        d = dict(d or {})
        uav = dict(d.pop("uav", {}) or {})
        obs = dict(d.pop("obstacle", {}) or {})
        sc = cls(name=str(d.pop("name", "unnamed")), description=str(d.pop("description", "")),
                 floor_z=float(d.pop("floor_z", 0.0)), time_origin=str(d.pop("time_origin", "first_thrust")))
        if d:
            raise ValueError("scenario %s: unknown key(s) %s" % (sc.name, sorted(d)))
        if sc.time_origin not in TIME_ORIGINS:
            raise ValueError("scenario %s: time_origin must be one of %s" % (sc.name, TIME_ORIGINS))
        sc.start = vec3(uav.pop("start", (0.0, 1.0, 0.0)), "uav.start")
        sc.yaw = float(uav.pop("yaw", 0.0))
        sc.held_until_thrust = bool(uav.pop("held_until_thrust", False))
        if uav:
            raise ValueError("scenario %s: unknown uav key(s) %s" % (sc.name, sorted(uav)))
        if sc.start[2] < sc.floor_z:
            raise ValueError("scenario %s: uav.start is below the floor" % sc.name)
        sc.obstacle_radius = float(obs.pop("radius", 0.1))
        sc.throws = [Throw.from_dict(th) for th in (obs.pop("throws", None) or [])]
        if obs:
            raise ValueError("scenario %s: unknown obstacle key(s) %s" % (sc.name, sorted(obs)))
        if not (math.isfinite(sc.yaw) and sc.obstacle_radius > 0):
            raise ValueError("scenario %s: yaw must be finite and obstacle.radius > 0" % sc.name)
        return sc


def load(name_or_path):
    """A Scenario from a file path, or a name in config/scenarios (``scenario2`` or ``scenario2.yaml``)."""
    with open(paths.resolve(name_or_path, "scenarios")) as f:
        return Scenario.from_dict(yaml.safe_load(f))
