"""Who drives ``cmd_vel`` on the drone: the unlock, the edge or the failsafe (ROS-free).

- ``unlock``: before the first edge command, zero-thrust cmd_vel at ``unlock_rate`` releases the
  Crazyflie firmware's thrust lock (it arms only after a zero-thrust setpoint).
- ``edge``: every valid edge command becomes one cmd_vel (crazyflie_cmd conversion). A command
  with a non-finite field is refused (counted) and never reaches the motors.
- ``failsafe``: no command for ``failsafe.timeout`` s: LinkLossFailsafe flies until commands
  come back (only if ``failsafe.enabled``; otherwise nothing is published and the firmware's own
  watchdog acts).

Outputs are the cmd_vel field dicts of ``crazyflie_cmd.command_to_twist_fields``.
"""
from paced5g_msgs import crazyflie_cmd
from paced5g_tunnel.failsafe import FailsafeParams, LinkLossFailsafe

UNLOCK = "unlock"
EDGE = "edge"
FAILSAFE = "failsafe"
IDLE = "idle"   # edge silent and failsafe disabled: publish nothing

ZERO_TWIST = {"linear_x": 0.0, "linear_y": 0.0, "linear_z": 0.0, "angular_z": 0.0}


class CommandArbiter:
    def __init__(self, unlock_rate=10.0, failsafe=None):
        self.unlock_rate = float(unlock_rate)
        self.fp = failsafe if isinstance(failsafe, FailsafeParams) else FailsafeParams.from_dict(failsafe)
        self.failsafe = LinkLossFailsafe(self.fp)
        self.mode = UNLOCK
        self.commands = 0
        self.refused = 0
        self._t_cmd = None
        self._t_out = None

    def on_command(self, thrust, roll, pitch, yaw_rate, now):
        """An edge command arrived: its cmd_vel fields, or None if it must be dropped."""
        try:
            fields = crazyflie_cmd.command_to_twist_fields(thrust, roll, pitch, yaw_rate)
        except (ValueError, TypeError):
            self.refused += 1
            return None
        self.commands += 1
        self._t_cmd = now
        self.failsafe.observe_command(thrust, roll, pitch, now)
        if self.mode == FAILSAFE:
            self.failsafe.release()
        self.mode = EDGE
        return fields

    def on_odometry(self, now, position, velocity):
        self.failsafe.update_odometry(now, position, velocity)

    def tick(self, now):
        """Call at >= ``failsafe.rate`` Hz; returns cmd_vel fields to publish now, or None."""
        if self.mode == UNLOCK:
            if self.unlock_rate > 0 and self._due(now, self.unlock_rate):
                return dict(ZERO_TWIST)
            return None
        if self.mode == EDGE and now - self._t_cmd > self.fp.timeout:
            if not self.fp.enabled:
                self.mode = IDLE
                return None
            self.mode = FAILSAFE
            self.failsafe.engage(now)
            self._t_out = None
        if self.mode == FAILSAFE and self._due(now, self.fp.rate):
            return crazyflie_cmd.command_to_twist_fields(*self.failsafe.command(now))
        return None

    def _due(self, now, rate):
        # 0.9: a timer running at exactly ``rate`` must not skip every other tick on jitter
        if self._t_out is None or now - self._t_out >= 0.9 / rate:
            self._t_out = now
            return True
        return False
