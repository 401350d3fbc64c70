"""Onboard link-loss failsafe: brake, hold, then land, on local odometry (ROS-free).

Without edge commands the Crazyflie firmware levels the attitude after 0.5 s (holding the last
thrust, so it drifts) and cuts the motors after 2 s, dropping the drone from wherever it is
(docs/sources.md#firmware-watchdog). After ``timeout`` seconds without a flown command this
module takes over instead. BRAKE first: a velocity loop a = -``brake_gain`` v (tilt bounded by
``max_tilt``, altitude held) until the horizontal speed is below ``brake_speed`` or
``brake_time`` has passed; a position loop started straight away would overshoot the point by
about v / omega (22 cm from 0.5 m/s on the realistic simulator). Then HOLD, for ``hold_time``
seconds, the point where the brake ended (the hold point; altitude: the one at engagement), then
descend at ``descent_rate`` and cut the motors ``cut_height`` above the floor. It only needs
the drone's own odometry (world-frame position and velocity, already on the onboard graph; the
arbiter rotates the odometry's body-frame twist to the world frame), and
the thrust the edge had been commanding (flown commands only): the mean of its vertical component (time constant
``hover_tau``) estimates the real hover thrust, so a battery sag or a mass error does not make
the hold sink (the nominal ``mass`` x ``gravity`` until commands were seen). If
that odometry is stale too, it flies "blind": level attitude at ``blind_thrust`` x hover thrust
(a slow sink) for at most ``blind_time``, then cuts. The onboard arbiter hands control back to
the edge as soon as it flies a command again.

The controller (a velocity loop while braking, a PD on position after) gives a desired
acceleration a, the altitude a PD in both; in the world frame, as the model's tilts (yaw 0: the
arbiter's conversion rotates them into the drone's heading, as it does the edge's), with the model's
thrust direction [cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)] (paper eq. 4, ZYX Euler)
the input u = (F, phi_d, theta_d) that produces  T = a + [0, 0, g]  is
F = m |T|, theta_d = atan2(T_x, T_z), phi_d = atan2(-T_y, sqrt(T_x^2 + T_z^2)), with m taken as
the estimated hover thrust / g.
"""
import math
from dataclasses import dataclass

from paced5g_msgs.params import Params

BRAKE = "brake"
HOLD = "hold"
DESCEND = "descend"
BLIND = "blind"
CUT = "cut"


@dataclass
class FailsafeParams(Params):
    SECTION = "failsafe"

    enabled: bool = True
    odometry_topic: str = "uav/odometry"   # the drone's own odometry ('out' topic of the onboard endpoint)
    timeout: float = 0.25        # [s] without an edge command before taking over (firmware levels at 0.5 s)
    rate: float = 50.0           # [Hz] cmd_vel rate while in charge
    brake_gain: float = 3.0      # [1/s] BRAKE: a = -brake_gain v (horizontal)
    brake_speed: float = 0.05    # [m/s] BRAKE ends below this horizontal speed ...
    brake_time: float = 1.5      # [s] ... or after this long
    hold_time: float = 5.0       # [s] hovering at the hold point before the descent (longer than a respawn or a short outage)
    descent_rate: float = 0.3    # [m/s]
    floor: float = 0.0           # world z of the floor [m]
    cut_height: float = 0.05     # motors off this far above the floor [m]
    odom_timeout: float = 0.2    # [s] older odometry is not flown on
    blind_thrust: float = 0.98   # thrust without odometry, fraction of (estimated) hover: ~0.2 m/s^2 sink
    blind_time: float = 2.0      # [s] blind flight before the cut
    mass: float = 0.027          # [kg]
    gravity: float = 9.81        # [m/s^2]
    kp_xy: float = 1.2           # [1/s^2]
    kd_xy: float = 1.6           # [1/s]
    kp_z: float = 4.0            # [1/s^2]
    kd_z: float = 3.0            # [1/s]
    max_tilt: float = 0.26       # [rad] (15 deg)
    max_thrust: float = 1.8      # fraction of hover
    hover_tau: float = 1.0       # [s] time constant of the hover-thrust estimate from edge commands

    def check(self):
        if min(self.timeout, self.rate, self.descent_rate, self.mass, self.gravity, self.odom_timeout,
               self.hover_tau, self.brake_gain, self.brake_speed) <= 0 or self.brake_time < 0:
            raise ValueError("failsafe: timeout, rate, descent_rate, mass, gravity, odom_timeout, hover_tau, "
                             "brake_gain, brake_speed must be positive, brake_time >= 0")

    @property
    def hover_thrust(self):
        return self.mass * self.gravity


class LinkLossFailsafe:
    """The state machine and the position controller; inputs are plain numbers."""

    def __init__(self, params):
        self.p = params
        self.phase = None            # None (not in charge), BRAKE, HOLD, DESCEND, BLIND, CUT
        self.engagements = 0
        self._odom = None            # (t, (x, y, z), (vx, vy, vz))
        self._hold = None            # BRAKE: (None, None, z); HOLD, DESCEND: the hold point
        self._t_phase = 0.0
        self.hover = params.hover_thrust   # estimated hover thrust [N]
        self._t_cmd = None

    def observe_command(self, thrust, roll, pitch, now):
        """Track the vertical thrust the edge commanded (finite commands only)."""
        lo, hi = 0.7 * self.p.hover_thrust, 1.4 * self.p.hover_thrust
        vertical = min(max(thrust * math.cos(roll) * math.cos(pitch), lo), hi)
        if self._t_cmd is None:
            self.hover = vertical
        else:
            w = min(1.0, max(0.0, now - self._t_cmd) / self.p.hover_tau)
            self.hover += w * (vertical - self.hover)
        self._t_cmd = now

    def update_odometry(self, t, position, velocity):
        self._odom = (t, tuple(float(v) for v in position), tuple(float(v) for v in velocity))

    def _fresh_odom(self, now):
        o = self._odom
        if o is None or now - o[0] > self.p.odom_timeout:
            return None
        if not all(math.isfinite(v) for v in o[1] + o[2]):
            return None
        return o

    def engage(self, now):
        self.engagements += 1
        o = self._fresh_odom(now)
        if o is None:
            self._enter(BLIND, now)
        elif o[1][2] <= self.p.floor + self.p.cut_height:
            self._enter(CUT, now)
        else:
            self._hold = (None, None, o[1][2])
            self._enter(BRAKE, now)

    @property
    def hold_point(self):
        """(x, y, z) held [m], None while braking or not holding."""
        h = self._hold
        return None if self.phase not in (HOLD, DESCEND) or h is None or h[0] is None else h

    def release(self):
        self.phase = None

    def _enter(self, phase, now):
        self.phase = phase
        self._t_phase = now

    def command(self, now):
        """(F [N], phi_d [rad], theta_d [rad], yaw rate [rad/s]) to fly now."""
        p = self.p
        if self.phase is None:
            raise RuntimeError("failsafe not engaged")
        o = self._fresh_odom(now)
        if self.phase in (BRAKE, HOLD, DESCEND) and o is None:
            self._enter(BLIND, now)
        if self.phase == BLIND and now - self._t_phase >= p.blind_time:
            self._enter(CUT, now)
        if self.phase == CUT:
            return 0.0, 0.0, 0.0, 0.0
        if self.phase == BLIND:
            return p.blind_thrust * self.hover, 0.0, 0.0, 0.0
        _, pos, vel = o
        if self.phase == BRAKE and (math.hypot(vel[0], vel[1]) < p.brake_speed
                                    or now - self._t_phase >= p.brake_time):
            self._hold = (pos[0], pos[1], self._hold[2])
            self._enter(HOLD, now)
        if self.phase == HOLD and now - self._t_phase >= p.hold_time:
            self._enter(DESCEND, now)
        x_r, y_r, z_r = self._hold
        vz_r = 0.0
        if self.phase == DESCEND:
            z_r = max(z_r - p.descent_rate * (now - self._t_phase), p.floor)
            vz_r = -p.descent_rate if z_r > p.floor else 0.0
            if pos[2] <= p.floor + p.cut_height:
                self._enter(CUT, now)
                return 0.0, 0.0, 0.0, 0.0
        az = p.kp_z * (z_r - pos[2]) + p.kd_z * (vz_r - vel[2])
        if self.phase == BRAKE:   # a velocity loop along -v
            return self._input_for(-p.brake_gain * vel[0], -p.brake_gain * vel[1], az)
        ax = p.kp_xy * (x_r - pos[0]) - p.kd_xy * vel[0]
        ay = p.kp_xy * (y_r - pos[1]) - p.kd_xy * vel[1]
        return self._input_for(ax, ay, az)

    def _input_for(self, ax, ay, az):
        p = self.p
        g = p.gravity
        # limit the tilt by scaling the horizontal demand, keep the vertical one
        tz = max(az + g, 0.2 * g)
        lim = tz * math.tan(p.max_tilt)
        h = math.hypot(ax, ay)
        if h > lim:
            ax, ay = ax * lim / h, ay * lim / h
        f = self.hover / g * math.sqrt(ax * ax + ay * ay + tz * tz)
        f = min(f, p.max_thrust * self.hover)
        theta = math.atan2(ax, tz)
        phi = math.atan2(-ay, math.hypot(ax, tz))
        return f, phi, theta, 0.0
