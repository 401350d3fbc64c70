"""The Crazyflie firmware as far as the paper's control loop sees it (ROS-free).

* Legacy RPYT setpoints (crtp_commander_rpyt.c): thrust is locked after boot and after a
  watchdog cut-off until a zero-thrust setpoint arrives; thrust below 1000 means motors off;
  thrust is capped at 60000; the legacy pitch is nose-up positive (negated back here); the
  legacy yaw rate is inverted too ("legacy rate input is inverted": a positive value turns the
  drone clockwise seen from above, docs/sources.md#crazyflie-yaw), so it is negated here.
* Setpoint watchdog (commander/supervisor): no setpoint for 0.5 s -> level attitude, thrust
  held; for 2 s -> motors off, and the next setpoint finds the thrust locked again.
* Attitude controller at 500 Hz: a cascaded P (angle) / PI (body rate) loop like the
  firmware's PID controller, in SI units, on the true attitude (a perfect onboard estimator).
  Its gains are tuned so that the closed-loop roll/pitch response is close to the first order
  the MPC's model assumes (paper eqs. 2-3: time constant ~0.2 s, gain 1); the rotor lag and
  the rate loop make it a little more than first order, which is the intended mismatch.
  Legacy mode has no tilt compensation: the thrust command is the body-axis thrust.
  These defaults are the ``nominal`` mismatch preset's; the ``realistic`` one has its own
  gains for its slower motors (config/crazyflie.yaml, paced5g_sim.mismatch).
* Battery sag (``battery_sag``, a model-mismatch setting): the thrust a PWM command produces
  falls linearly with the time the motors have run, by ``battery_sag`` after
  ``battery_sag_time`` seconds, and stays there (README.md "Model mismatch"). This model of
  the firmware does not compensate it.
"""
import math
from dataclasses import dataclass

from paced5g_msgs.crazyflie_cmd import pwm_to_motor_thrust
from paced5g_msgs.params import Params
from paced5g_sim import physics

MIN_THRUST = 1000      # below this the legacy commander stops the motors
MAX_THRUST = 60000     # the legacy commander's cap


@dataclass
class FirmwareParams(Params):
    SECTION = "firmware"   # of config/crazyflie.yaml

    rate: float = 500.0               # attitude loop rate [Hz]
    attitude_kp: float = 4.85         # roll/pitch angle -> body rate gain [1/s]
    yaw_kp: float = 3.0               # yaw angle -> yaw rate gain [1/s]
    rate_kp: tuple = (45.0, 45.0, 20.0)   # body rate -> angular acceleration gains [1/s]
    rate_ki: tuple = (60.0, 60.0, 10.0)   # integral gains [1/s^2]
    rate_integral_limit: float = 1.0  # |integral of the rate error| [rad]
    rate_max: float = 12.566          # commanded body rate limit [rad/s] (720 deg/s)
    level_timeout: float = 0.5        # watchdog: level the attitude after [s]
    cutoff_timeout: float = 2.0       # watchdog: motors off and thrust re-locked after [s]

    def check(self):
        if not (self.rate > 0 and self.level_timeout > 0 and self.cutoff_timeout > self.level_timeout):
            raise ValueError("firmware: need rate > 0 and 0 < level_timeout < cutoff_timeout: %r" % (self,))


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Firmware:
    """Setpoint handling, safety state machine and the attitude controller of one Crazyflie."""

    def __init__(self, params, quad_params, battery_sag=0.0, battery_sag_time=300.0):
        if not (0.0 <= battery_sag < 1.0 and battery_sag_time > 0):
            raise ValueError("firmware: need 0 <= battery_sag < 1 and battery_sag_time > 0")
        self.p = params
        self.qp = quad_params
        self.dt = 1.0 / params.rate
        self.battery_sag = float(battery_sag)
        self.battery_sag_time = float(battery_sag_time)
        self.motor_time = 0.0             # [s] the motors have run (what drains the battery)
        self._fmax = quad_params.max_motor_thrust
        self.thrust_locked = True
        self.priority_disabled = True     # as after boot: the first setpoint finds thrust locked
        self.setpoint = None              # last LegacySetpoint received
        self.last_setpoint_time = None
        self.thrust = 0                   # effective thrust command after lock/min/max [0..60000]
        self.watchdog = "none"            # "none" | "level" | "cutoff"
        self.counts = {"watchdog_level": 0, "watchdog_cutoff": 0, "locked_setpoints": 0}
        self._integral = [0.0, 0.0, 0.0]
        self._yaw_des = 0.0
        self._motors = [0.0] * 4

    # --- setpoints -------------------------------------------------------------------------
    def receive(self, t, sp):
        """A legacy setpoint (driver output) arrives at time ``t`` [s]."""
        if self.priority_disabled:
            self.thrust_locked = True
        if sp.thrust == 0:
            self.thrust_locked = False
        if self.thrust_locked and sp.thrust != 0:
            self.counts["locked_setpoints"] += 1
        self.priority_disabled = False
        self.setpoint = sp
        self.last_setpoint_time = t
        if self.thrust_locked or sp.thrust < MIN_THRUST:
            self.thrust = 0
        else:
            self.thrust = min(sp.thrust, MAX_THRUST)

    def force_unlocked(self, t, sp):
        """Start as if already flying with setpoint ``sp`` (for tests that start in the air)."""
        self.priority_disabled = False
        self.thrust_locked = False
        self.receive(t, sp)

    @property
    def thrust_factor(self):
        """Thrust per PWM now relative to a full battery (1 - battery_sag at and after battery_sag_time)."""
        if self.battery_sag == 0.0:
            return 1.0
        return 1.0 - self.battery_sag * min(self.motor_time / self.battery_sag_time, 1.0)

    @property
    def motors_off(self):
        """True when no thrust reaches the motors (locked, never commanded, or cut by the watchdog)."""
        return self.thrust == 0 or self.watchdog == "cutoff" or self.setpoint is None

    # --- the 500 Hz loop ---------------------------------------------------------------------
    def _update_watchdog(self, t):
        if self.setpoint is None:
            return
        age = t - self.last_setpoint_time
        if age > self.p.cutoff_timeout:
            if self.watchdog != "cutoff":
                self.counts["watchdog_cutoff"] += 1
            self.watchdog = "cutoff"
            self.priority_disabled = True
        elif age > self.p.level_timeout:
            if self.watchdog != "level":
                self.counts["watchdog_level"] += 1
            self.watchdog = "level"
        else:
            self.watchdog = "none"

    def desired(self):
        """(phi_d, theta_d [rad], yaw rate [rad/s]) the controller tracks now, in the model's signs."""
        sp = self.setpoint
        if sp is None or self.watchdog != "none":
            return 0.0, 0.0, 0.0
        # legacy pitch is nose-up positive: the firmware negates it back (net: theta_d = linear.x);
        # the legacy yaw rate is clockwise positive: negated into the ENU (counter-clockwise) rate
        return math.radians(sp.roll), -math.radians(sp.pitch), -math.radians(sp.yawrate)

    def update(self, t, s):
        """Run one attitude-loop tick at time ``t`` on body state ``s``; returns 4 motor thrusts [N]."""
        self._update_watchdog(t)
        roll, pitch, yaw = physics.euler_zyx(s)
        if self.motors_off:
            self._integral = [0.0, 0.0, 0.0]
            self._yaw_des = yaw
            self._motors = [0.0] * 4
            return self._motors
        p, dt = self.p, self.dt
        self.motor_time += dt
        phi_d, theta_d, yawrate_d = self.desired()
        self._yaw_des = _wrap(self._yaw_des + yawrate_d * dt)
        lim = p.rate_max
        rate_des = (p.attitude_kp * (phi_d - roll), p.attitude_kp * (theta_d - pitch),
                    p.yaw_kp * _wrap(self._yaw_des - yaw))
        rates = (s[10], s[11], s[12])
        ilim = p.rate_integral_limit
        acc = []
        for i in range(3):
            e = min(max(rate_des[i], -lim), lim) - rates[i]
            self._integral[i] = min(max(self._integral[i] + e * dt, -ilim), ilim)
            acc.append(p.rate_kp[i] * e + p.rate_ki[i] * self._integral[i])
        ixx, iyy, izz = self.qp.inertia
        k = self.thrust_factor
        base = pwm_to_motor_thrust(self.thrust) * k
        self._motors = physics.mix(base, ixx * acc[0], iyy * acc[1], izz * acc[2], self.qp, self._fmax * k)
        return self._motors
