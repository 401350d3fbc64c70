"""The simulated world, ROS-free: one Crazyflie (driver, firmware, body), the mocap, the balls.

Time advances in fixed physics steps ``dt`` (default 2 ms, RK4); the firmware's attitude
loop runs every ``firmware_divider``-th step (500 Hz), the mocap samples on its own grid
(100 Hz). Nothing here knows about wall time: :mod:`paced5g_sim.pacer` and the node decide
when to call :meth:`CrazyflieSim.step`, so the same code runs faster or slower than real time.

The world flies the *truth*: the YAML's physics and firmware sections with the chosen model
mismatch preset applied (:mod:`paced5g_sim.mismatch`). :meth:`SimConfig.from_dict` is the one
place that resolution happens, for :func:`load_config` and the node alike.
"""
import math
import os
from dataclasses import dataclass, field

import yaml

from paced5g_msgs.params import Params
from paced5g_sim import driver, paths, physics
from paced5g_sim import mismatch as _mismatch
from paced5g_sim.firmware import Firmware, FirmwareParams
from paced5g_sim.mismatch import Mismatch
from paced5g_sim.mocap import Mocap, MocapParams
from paced5g_sim.obstacle import make_balls
from paced5g_sim.physics import QuadParams
from paced5g_sim.scenario import Scenario
from paced5g_sim.wind import Wind

UAV_RADIUS = 0.065   # Crazyflie 2.0 with propellers, centre to prop tip [m] (hit counting only)


@dataclass
class SimConfig(Params):
    """The ``crazyflie_sim`` mapping of config/crazyflie.yaml: the world, then the node's run settings.

    Built by :meth:`from_dict` (or :func:`load_config`), ``physics`` and ``firmware`` are the
    truth the world flies: the mapping's sections with the mismatch preset ``mismatch`` and the
    ``mismatch_overrides`` applied. ``nominal_physics`` / ``nominal_firmware`` are the sections
    as written (the nominal Crazyflie), ``resolved_mismatch`` the Mismatch that was applied.
    """

    SECTION = "crazyflie_sim"

    physics: QuadParams = field(default_factory=QuadParams)
    firmware: FirmwareParams = field(default_factory=FirmwareParams)
    mocap: MocapParams = field(default_factory=MocapParams)
    mismatch: str = _mismatch.NOMINAL  # preset name: how the truth departs from the controller's model
    mismatch_presets: dict = field(default_factory=dict)    # name -> Mismatch fields (+ base, physics, firmware)
    mismatch_overrides: dict = field(default_factory=dict)  # merged on top of the chosen preset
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
    clock_offset: float = 0.0         # [s] the drone PC's clock minus true time, on the odometry stamps
                                      # only (tests: a PC whose clock is off); sim/ground_truth stays true
    scenario: dict = field(default_factory=dict)   # config/scenarios/*.yaml, loaded by the launch file
    # set by from_dict, not from the mapping
    resolved_mismatch: Mismatch = field(init=False, default_factory=Mismatch)
    nominal_physics: QuadParams = field(init=False, default=None)
    nominal_firmware: FirmwareParams = field(init=False, default=None)

    def __post_init__(self):
        self.nominal_physics = self.physics
        self.nominal_firmware = self.firmware

    @classmethod
    def from_dict(cls, d=None, section=None, mismatch=None, overrides=None):
        """The world's config from a ``crazyflie_sim`` mapping (the YAML's, or the node's rosparams).

        ``mismatch`` (a preset name) replaces the mapping's ``mismatch``; ``overrides`` (a mapping
        of Mismatch fields) is merged on top of the mapping's ``mismatch_overrides``. Unknown
        presets or keys are ValueErrors.
        """
        section = section or cls.SECTION
        if d is None:
            d = {}
        if not isinstance(d, dict):
            raise ValueError("%s must be a mapping, got %r" % (section, d))
        if mismatch is not None:
            d = dict(d, mismatch=mismatch)
        cfg = super().from_dict(d, section)      # types and keys; physics/firmware as written
        m = _mismatch.resolve(cfg.mismatch_presets, cfg.mismatch, cfg.mismatch_overrides, overrides,
                              section=section + ".mismatch_presets")
        cfg.physics, cfg.firmware = m.apply(cfg.nominal_physics, cfg.nominal_firmware)
        cfg.resolved_mismatch = m
        cfg.check()
        return cfg

    def mismatch_summary(self):
        """The headline numbers of the truth (for logs, reports and benchmark tables)."""
        qp, fw, m = self.physics, self.firmware, self.resolved_mismatch
        return {"preset": self.mismatch, "mass": qp.mass, "mass_scale": m.mass_scale,
                "motor_tau_up": qp.motor_tau_up, "motor_tau_down": qp.motor_tau_down,
                "attitude_kp": fw.attitude_kp, "rate_kp": list(fw.rate_kp), "rate_ki": list(fw.rate_ki),
                "attitude_time_scale": m.attitude_time_scale, "battery_sag": m.battery_sag,
                "battery_sag_time": m.battery_sag_time, "wind": list(m.wind), "gust_intensity": m.gust_intensity,
                "gust_time_constant": m.gust_time_constant, "seed": m.seed}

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


def load_config(path=None, mismatch=None, overrides=None):
    """SimConfig from config/crazyflie.yaml (or ``path``), key ``crazyflie_sim``; also returns the raw mapping.

    ``mismatch``: a preset name (None: the YAML's ``mismatch``); ``overrides``: Mismatch fields
    merged on top of the preset and the YAML's ``mismatch_overrides``, e.g.
    ``load_config(mismatch="realistic", overrides={"mass_scale": 1.2, "wind": [0.5, 0, 0]})``.
    The raw mapping is the file's, unchanged.
    """
    with open(path or os.path.join(paths.config_dir(), "crazyflie.yaml")) as f:
        raw = yaml.safe_load(f)["crazyflie_sim"]
    return SimConfig.from_dict(raw, mismatch=mismatch, overrides=overrides), raw


class CrazyflieSim:
    def __init__(self, cfg, scenario=None):
        self.cfg = cfg
        self.sc = scenario or Scenario()
        qp, m = cfg.physics, cfg.resolved_mismatch
        self.quad = physics.Quadrotor(qp, self.sc.start, self.sc.yaw, self.sc.floor_z)
        self.fw = Firmware(cfg.firmware, qp, m.battery_sag, m.battery_sag_time)
        self.wind = Wind.from_mismatch(m, cfg.dt)
        self.quad.wind = self.wind.velocity
        self.balls = make_balls(self.sc.throws, self.sc.floor_z, qp.gravity, self.sc.obstacle_radius)
        self.ball = self.balls[0]     # the one ball of single-ball scenarios (older callers)
        self.ball_names = ["obstacle_%d" % i for i in range(len(self.balls))]   # odometry child_frame_id
        self.mocap = Mocap(cfg.mocap, ("uav",) + tuple(self.ball_names))
        self._acc, self._v_prev = (0.0, 0.0, 0.0), None   # the UAV's low-passed acceleration (aim.predict)
        self.counts = driver.new_counts()
        self.counts.update(obstacle_hits=0, floor_impacts=0)
        self.steps = 0
        self.t = 0.0
        self.held = self.sc.held_until_thrust
        self.scenario_t0 = 0.0 if self.sc.time_origin == "start" else None
        self._motor_cmd = [0.0] * 4
        self._div = cfg.firmware_divider
        self._hit_launch = [0] * len(self.balls)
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
            if not self.wind.steady:
                self.wind.step()      # in place: quad.wind is the same list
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
        self._track_acceleration()
        if self.scenario_t0 is not None:
            for i, b in enumerate(self.balls):
                b.update(self.t - self.scenario_t0, quad.position, quad.velocity, self._acc)
                self._count_hit(i, b)

    def _track_acceleration(self):
        """A thrower leading the drone by its acceleration sees it over ~50 ms, not one step."""
        v = self.quad.velocity
        if self._v_prev is not None:
            a = min(1.0, self.cfg.dt / 0.05)
            self._acc = tuple(ac + a * ((vn - vp) / self.cfg.dt - ac) for ac, vn, vp in zip(self._acc, v, self._v_prev))
        self._v_prev = v

    def _count_hit(self, i, b):
        if not b.active or self._hit_launch[i] == b.launches:
            return
        d = math.sqrt(sum((a - c) ** 2 for a, c in zip(b.position, self.quad.position)))
        if d < b.radius + UAV_RADIUS:
            self.counts["obstacle_hits"] += 1
            self._hit_launch[i] = b.launches   # one hit per throw of each ball

    # --- output --------------------------------------------------------------------------------
    def mocap_due(self):
        return self.mocap.due(self.t)

    def sample_mocap(self):
        """{'uav': (active, pos, quat, vel), 'obstacle_0': (...), 'obstacle_1': ...} as the mocap
        bridge reports them (keys are the odometry child_frame_ids)."""
        tr = self.mocap.tracks
        out = {"uav": (True,) + tr["uav"].sample(self.quad.position, self.quad.quaternion)}
        for name, b in zip(self.ball_names, self.balls):
            if b.active:
                out[name] = (True,) + tr[name].sample(b.position)
            else:
                tr[name].reset()
                out[name] = (False, b.position, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        return out

    def nearest_ball(self):
        """The active ball nearest the UAV, else ball 0 (SimGroundTruth's single obstacle fields)."""
        p = self.quad.position
        live = [b for b in self.balls if b.active]
        if not live:
            return self.balls[0]
        return min(live, key=lambda b: sum((a - c) ** 2 for a, c in zip(b.position, p)))

    def ground_truth(self):
        """Truth for evaluation only (SimGroundTruth fields): every ball in ``obstacles_*`` (index =
        ball), and the nearest active one in the single ``obstacle_*`` fields for older readers."""
        roll, pitch, yaw = self.quad.euler()
        b = self.nearest_ball()
        return {"position": self.quad.position, "velocity": self.quad.velocity,
                "orientation": self.quad.quaternion, "roll": roll, "pitch": pitch, "yaw": yaw,
                "motor_thrust": self.quad.motor_thrusts(), "motors_locked": self.fw.motors_off,
                "obstacle_active": b.active, "obstacle_position": b.position, "obstacle_velocity": b.velocity,
                "obstacles_active": [x.active for x in self.balls],
                "obstacles_position": [x.position for x in self.balls],
                "obstacles_velocity": [x.velocity for x in self.balls]}

    def stats(self):
        """Counters: commands accepted/rejected/clamped, firmware watchdog events, hits."""
        out = dict(self.counts)
        out.update(self.fw.counts)
        out.update(sim_time=self.t, steps=self.steps, obstacle_launches=sum(b.launches for b in self.balls))
        return out
