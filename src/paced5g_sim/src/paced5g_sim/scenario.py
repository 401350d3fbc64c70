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
from dataclasses import dataclass, field

import yaml

from paced5g_msgs.params import Params
from paced5g_sim import paths
from paced5g_sim.obstacle import Throw

TIME_ORIGINS = ("first_thrust", "start")


@dataclass
class Scenario(Params):
    """What the simulator needs of a scenario, flat; checked however it is made (from a file by
    :meth:`from_dict`, or in code by the closed loop and the tests)."""

    SECTION = "scenario"

    name: str = "unnamed"
    description: str = ""
    floor_z: float = 0.0
    time_origin: str = "first_thrust"
    start: tuple = (0.0, 1.0, 0.0)
    yaw: float = 0.0
    held_until_thrust: bool = False
    obstacle_radius: float = 0.1
    throws: list = field(default_factory=list)

    def __post_init__(self):
        self.check()

    def check(self):
        if self.time_origin not in TIME_ORIGINS:
            raise ValueError("scenario %s: time_origin must be one of %s" % (self.name, TIME_ORIGINS))
        if self.start[2] < self.floor_z:
            raise ValueError("scenario %s: uav.start is below the floor" % self.name)
        if not self.obstacle_radius > 0:
            raise ValueError("scenario %s: obstacle.radius must be > 0" % self.name)

    @classmethod
    def from_dict(cls, d=None, section=None):
        """From a scenario file's mapping (the nested layout of :class:`ScenarioFile`); errors
        name the scenario and the key."""
        name = d.get("name", "unnamed") if isinstance(d, dict) else "unnamed"
        f = ScenarioFile.from_dict(d, section or "scenario %s" % name)
        return cls(name=f.name, description=f.description, floor_z=f.floor_z, time_origin=f.time_origin,
                   start=f.uav.start, yaw=f.uav.yaw, held_until_thrust=f.uav.held_until_thrust,
                   obstacle_radius=f.obstacle.radius,
                   throws=[Throw.from_dict(th) for th in (f.obstacle.throws or [])])


# The file's layout; its defaults are Scenario's (one home), Scenario checks the values.
@dataclass
class UavSection(Params):
    """The file's ``uav`` mapping."""

    SECTION = "uav"

    start: tuple = Scenario.start
    yaw: float = Scenario.yaw
    held_until_thrust: bool = Scenario.held_until_thrust


@dataclass
class ObstacleSection(Params):
    """The file's ``obstacle`` mapping (each throw is parsed by ``Throw.from_dict``)."""

    SECTION = "obstacle"

    radius: float = Scenario.obstacle_radius
    throws: list = field(default_factory=list)


@dataclass
class ScenarioFile(Params):
    """A scenario file as written, before :class:`Scenario` flattens it."""

    SECTION = "scenario"

    name: str = Scenario.name
    description: str = Scenario.description
    floor_z: float = Scenario.floor_z
    time_origin: str = Scenario.time_origin
    uav: UavSection = field(default_factory=UavSection)
    obstacle: ObstacleSection = field(default_factory=ObstacleSection)


def load(name_or_path):
    """A Scenario from a file path, or a name in config/scenarios (``scenario2`` or ``scenario2.yaml``)."""
    with open(paths.resolve(name_or_path, "scenarios")) as f:
        return Scenario.from_dict(yaml.safe_load(f))
