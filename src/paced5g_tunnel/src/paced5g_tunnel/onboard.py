"""Who drives ``cmd_vel`` on the drone: the unlock, the edge or the failsafe (ROS-free).

- ``unlock``: before the first flown edge command, zero-thrust cmd_vel at ``unlock_rate``
  releases the Crazyflie firmware's thrust lock (it arms only after a zero-thrust setpoint).
- ``edge``: every edge command that passes becomes one cmd_vel (crazyflie_cmd conversion).
  Refused, counted by reason in ``refusals``, never flown: a non-finite field (``non_finite``);
  a stale or out-of-order command (``stale_age``, ``old_seq``: :mod:`paced5g_tunnel.freshness`); a
  command the edge marked BLIND (``blind``: it has no fresh solved plan behind it) or with a
  health value this code does not know (``unknown_health``). A refused command does not refresh
  the failsafe timer and does not release the failsafe: to the drone it is silence.
- ``failsafe``: no flown command for ``failsafe.timeout`` s: LinkLossFailsafe flies until a
  command is flown again (only if ``failsafe.enabled``; otherwise ``idle``: nothing is
  published and the firmware's own watchdog acts).

Outputs are the cmd_vel field dicts of ``crazyflie_cmd.command_to_twist_fields``. The tilts of
both the edge's commands and the failsafe's are world-frame (the MPC's model has no yaw); they are
rotated into the drone's heading by the yaw of the latest local odometry (the freshest there is:
it has not crossed the link), 0 before the first. Odometry twist is in the body frame
(nav_msgs' child_frame_id); :meth:`CommandArbiter.on_odometry` rotates it to the world frame the
failsafe flies on.
"""
import collections
import math

from paced5g_msgs import crazyflie_cmd
from paced5g_msgs.modes import HEALTH_BLIND, HEALTH_NAMES, HEALTH_OPTIMAL
from paced5g_msgs.rotations import quaternion_to_euler_zyx, rotate_to_world
from paced5g_tunnel.failsafe import FailsafeParams, LinkLossFailsafe
from paced5g_tunnel.freshness import CommandFreshness

UNLOCK = "unlock"
EDGE = "edge"
FAILSAFE = "failsafe"
IDLE = "idle"   # edge silent and failsafe disabled: publish nothing

NON_FINITE = "non_finite"
BLIND = "blind"
UNKNOWN_HEALTH = "unknown_health"

ZERO_TWIST = {"linear_x": 0.0, "linear_y": 0.0, "linear_z": 0.0, "angular_z": 0.0}


class CommandArbiter:
    def __init__(self, unlock_rate=10.0, failsafe=None, freshness=None):
        self.unlock_rate = float(unlock_rate)
        self.fp = failsafe if isinstance(failsafe, FailsafeParams) else FailsafeParams.from_dict(failsafe)
        self.failsafe = LinkLossFailsafe(self.fp)
        self.freshness = CommandFreshness(freshness)
        self.mode = UNLOCK
        self.commands = 0                       # flown
        self.refusals = collections.Counter()   # not flown, by reason
        self.last_refusal = None                # reason of the last on_command (None: flown)
        self._t_cmd = None
        self._t_out = None
        self.yaw = 0.0                          # of the latest local odometry [rad] (heading of the tilts)

    @property
    def refused(self):
        return sum(self.refusals.values())

    @property
    def state(self):
        """"unlock" | "edge" | "failsafe:<phase>" | "idle" (what ``arbiter/mode`` publishes)."""
        if self.mode == FAILSAFE:
            return "%s:%s" % (FAILSAFE, self.failsafe.phase)
        return self.mode

    def on_command(self, thrust, roll, pitch, yaw_rate, now, health=HEALTH_OPTIMAL, seq=None, stamp=None,
                   onboard_clock=None):
        """An edge command arrived at ``now`` (monotonic [s]): its cmd_vel fields, or None if it is
        refused (``last_refusal`` says why). ``stamp`` (edge clock) and ``onboard_clock`` (the
        drone's clock at receipt) [s] and ``seq`` feed the freshness check (skipped without them)."""
        try:
            fields = crazyflie_cmd.command_to_twist_fields(thrust, roll, pitch, yaw_rate, self.yaw)
            reason = self._refusal(now, health, seq, stamp, onboard_clock)
        except (ValueError, TypeError):
            fields, reason = None, NON_FINITE
        self.last_refusal = reason
        if reason is not None:
            self.refusals[reason] += 1
            return None
        if seq is not None and stamp is not None:
            self.freshness.flown(seq, stamp)
        self.commands += 1
        self._t_cmd = now
        self.failsafe.observe_command(thrust, roll, pitch, now)
        if self.mode == FAILSAFE:
            self.failsafe.release()
        self.mode = EDGE
        return fields

    def _refusal(self, now, health, seq, stamp, onboard_clock):
        """Why a command with finite fields is not flown, or None."""
        if seq is not None and stamp is not None and onboard_clock is not None:
            verdict = self.freshness.check(now, onboard_clock, stamp, seq)
            if verdict is not None:
                return verdict
        if health not in HEALTH_NAMES:
            return UNKNOWN_HEALTH
        if health == HEALTH_BLIND:
            return BLIND
        return None

    def on_odometry(self, now, position, velocity, orientation=None):
        """The drone's own odometry at ``now``: position [m, world], ``velocity`` [m/s] as its twist
        holds it, in the body frame of ``orientation`` (x, y, z, w); None: already world-frame,
        heading unknown. A quaternion off unit norm by more than 1 % (corrupt) or non-finite is
        ignored for the heading and the rotation, and the failsafe finds the odometry unusable."""
        if orientation is not None:
            q = tuple(float(c) for c in orientation)
            n = math.sqrt(sum(c * c for c in q))
            if not (math.isfinite(n) and abs(n - 1.0) <= 0.01):
                velocity = (math.nan, math.nan, math.nan)    # the failsafe's freshness check refuses NaN
            else:
                q = tuple(c / n for c in q)
                velocity = rotate_to_world(*q, tuple(float(v) for v in velocity))
                self.yaw = quaternion_to_euler_zyx(*q)[2]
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
            return crazyflie_cmd.command_to_twist_fields(*self.failsafe.command(now), yaw=self.yaw)
        return None

    def _due(self, now, rate):
        # 0.9: a timer running at exactly ``rate`` must not skip every other tick on jitter
        if self._t_out is None or now - self._t_out >= 0.9 / rate:
            self._t_out = now
            return True
        return False
