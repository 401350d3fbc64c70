"""The simulated world, ROS-free: one Crazyflie (driver, firmware, body), the mocap, the ball.

Time advances in fixed physics steps ``dt`` (default 2 ms, RK4); the firmware's attitude
loop runs every ``firmware_divider``-th step (500 Hz), the mocap samples on its own grid
(100 Hz). Nothing here knows about wall time: :mod:`paced5g_sim.pacer` and the node decide
when to call :meth:`CrazyflieSim.step`, so the same code runs faster or slower than real time.
"""
import math
import os
from dataclasses import dataclass, field

import yaml

from paced5g_msgs.params import Params
from paced5g_sim import driver, paths, physics
from paced5g_sim.firmware import Firmware, FirmwareParams
from paced5g_sim.mocap import Mocap, MocapParams
from paced5g_sim.obstacle import Ball
from paced5g_sim.physics import QuadParams
from paced5g_sim.scenario import Scenario

UAV_RADIUS = 0.065   # Crazyflie 2.0 with propellers, centre to prop tip [m] (hit counting only)


@dataclass
class SimConfig(Params):
    """The ``crazyflie_sim`` mapping of config/crazyflie.yaml: the world, then the node's run settings."""

    SECTION = "crazyflie_sim"

    physics: QuadParams = field(default_factory=QuadParams)
    firmware: FirmwareParams = field(default_factory=FirmwareParams)
    mocap: MocapParams = field(default_factory=MocapParams)
    dt: float = 0.002                 # physics step [s]
    angle_max: float = 30.0           # driver-side roll/pitch clamp [deg] (see driver.py)
    yaw_rate_max: float = 200.0       # [deg/s]
    # read by the node only (nodes/crazyflie_sim); 0 rates: every physics step
    real_time_factor: float = 1.0     # sim seconds per wall second
    publish_clock: bool = False       # publish /clock (sim time)
    clock_rate: float = 0.0           # /clock messages per sim second [Hz]
    ground_truth_rate: float = 0.0    # sim/ground_truth messages per sim second [Hz]
    max_lag: float = 0.1              # wall-clock stall [s] after which the pacer shifts its schedule
    stats_file: str = ""              # write the counters as JSON here at shutdown ("": don't)
    scenario: dict = field(default_factory=dict)   # config/scenarios/*.yaml, loaded by the launch file

    def check(self):
        div = self.firmware_divider
        if not (self.dt > 0 and abs(div * self.dt * self.firmware.rate - 1.0) < 1e-6):
            raise ValueError("dt=%g must divide the firmware period 1/%g into a whole number of steps"
                             % (self.dt, self.firmware.rate))
        if not (self.real_time_factor > 0 and self.clock_rate >= 0 and self.ground_truth_rate >= 0
                and self.max_lag > 0):
            raise ValueError("crazyflie_sim: need real_time_factor > 0, clock_rate and ground_truth_rate >= 0, "
                             "max_lag > 0")

    @property
    def firmware_divider(self):
        return max(1, int(round(1.0 / (self.firmware.rate * self.dt))))

    def every(self, rate):
        """Physics steps between messages at ``rate`` [Hz] per sim second (0 or above 1/dt: every step)."""
        return max(1, int(round(1.0 / (rate * self.dt)))) if rate > 0 else 1


def load_config(path=None):
    """SimConfig from config/crazyflie.yaml (or ``path``), key ``crazyflie_sim``; also returns the raw mapping."""
    with open(path or os.path.join(paths.config_dir(), "crazyflie.yaml")) as f:
        raw = yaml.safe_load(f)["crazyflie_sim"]
    return SimConfig.from_dict(raw), raw


class CrazyflieSim:
    def __init__(self, cfg, scenario=None):
        self.cfg = cfg
        self.sc = scenario or Scenario()
        qp = cfg.physics
        self.quad = physics.Quadrotor(qp, self.sc.start, self.sc.yaw, self.sc.floor_z)
        self.fw = Firmware(cfg.firmware, qp)
        self.mocap = Mocap(cfg.mocap)
        self.ball = Ball(self.sc.throws, self.sc.floor_z, qp.gravity, self.sc.obstacle_radius)
        self.counts = driver.new_counts()
        self.counts.update(obstacle_hits=0, floor_impacts=0)
        self.steps = 0
        self.t = 0.0
        self.held = self.sc.held_until_thrust
        self.scenario_t0 = 0.0 if self.sc.time_origin == "start" else None
        self._motor_cmd = [0.0] * 4
        self._div = cfg.firmware_divider
        self._hit_launch = 0
        self._airborne = self.sc.start[2] > self.sc.floor_z

    # --- input ---------------------------------------------------------------------------------
    def command(self, linear_x, linear_y, linear_z, angular_z):
        """A cmd_vel arrives now (crazyflie_ros fields). Returns False if it was rejected."""
        sp = driver.cmd_vel_to_setpoint(linear_x, linear_y, linear_z, angular_z, self.counts,
                                        self.cfg.angle_max, self.cfg.yaw_rate_max)
        if sp is None:
            return False
        self.fw.receive(self.t, sp)
        return True

    # --- time ----------------------------------------------------------------------------------
    @property
    def scenario_time(self):
        """Scenario clock [s] (None before its origin, e.g. before take-off)."""
        return None if self.scenario_t0 is None else self.t - self.scenario_t0

    def step(self):
        """Advance one physics step."""
        cfg, quad = self.cfg, self.quad
        if self.steps % self._div == 0:
            self._motor_cmd = self.fw.update(self.t, quad.s)
        if self.held:
            if not self.fw.motors_off:
                # released as the motors spin up: rotors start at their commanded speeds
                self.held = False
                quad.set_rotor_speeds([physics.rotor_speed_for_thrust(f, cfg.physics) for f in self._motor_cmd])
        if not self.held:
            vz_before = quad.s[5]
            quad.step(self._motor_cmd, cfg.dt)
            if quad.on_floor and self._airborne and vz_before < -0.5:
                self.counts["floor_impacts"] += 1
            self._airborne = not quad.on_floor
            if not quad.is_finite():   # cannot happen with validated inputs; never let it spread
                raise FloatingPointError("physics produced a non-finite state at t=%.3f" % self.t)
        self.steps += 1
        self.t = self.steps * cfg.dt
        if self.scenario_t0 is None and not self.fw.motors_off:
            self.scenario_t0 = self.t
        if self.scenario_t0 is not None:
            self.ball.update(self.t - self.scenario_t0, quad.position, quad.velocity)
            self._count_hit()

    def _count_hit(self):
        b = self.ball
        if not b.active or self._hit_launch == b.launches:
            return
        d = math.sqrt(sum((a - c) ** 2 for a, c in zip(b.position, self.quad.position)))
        if d < b.radius + UAV_RADIUS:
            self.counts["obstacle_hits"] += 1
            self._hit_launch = b.launches   # one hit per throw

    # --- output --------------------------------------------------------------------------------
    def mocap_due(self):
        return self.mocap.due(self.t)

    def sample_mocap(self):
        """{'uav': (active, pos, quat, vel), 'obstacle': (...)} as the mocap bridge reports them."""
        tr = self.mocap.tracks
        uav = (True,) + tr["uav"].sample(self.quad.position, self.quad.quaternion)
        b = self.ball
        if b.active:
            obs = (True,) + tr["obstacle"].sample(b.position)
        else:
            tr["obstacle"].reset()
            obs = (False, b.position, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        return {"uav": uav, "obstacle": obs}

    def ground_truth(self):
        """Truth for evaluation only (SimGroundTruth fields)."""
        roll, pitch, yaw = self.quad.euler()
        b = self.ball
        return {"position": self.quad.position, "velocity": self.quad.velocity,
                "orientation": self.quad.quaternion, "roll": roll, "pitch": pitch, "yaw": yaw,
                "motor_thrust": self.quad.motor_thrusts(), "motors_locked": self.fw.motors_off,
                "obstacle_active": b.active, "obstacle_position": b.position, "obstacle_velocity": b.velocity}

    def stats(self):
        """Counters: commands accepted/rejected/clamped, firmware watchdog events, hits."""
        out = dict(self.counts)
        out.update(self.fw.counts)
        out.update(sim_time=self.t, steps=self.steps, obstacle_launches=self.ball.launches)
        return out
