"""The onboard driver on crazyflie-lib-python (cflib): cmd_vel in, legacy RPYT setpoints out (ROS-free).

crazyflie_ros is deprecated (since 2021); cflib's ``Commander.send_setpoint(roll, pitch, yawrate,
thrust)`` reaches the same legacy RPYT commander. This module is the whole driver except the ROS
plumbing (``nodes/cflib_driver``) and cflib itself: it is handed a ``Crazyflie``-like object (cflib's
own, or ``cflib_fake.FakeCrazyflie`` in tests and dry runs) and only calls what both have:
``open_link``, ``close_link``, the ``connected`` / ``connection_failed`` / ``connection_lost`` /
``disconnected`` / ``link_quality_updated`` callers, ``commander``, ``log.add_config`` and
``platform.send_arming_request``.

Semantics, so the drone flies a cmd_vel exactly as under crazyflie_ros's ``cmdVelChanged``
(paced5g_sim.driver, the same conversion the simulator uses):
  * every accepted cmd_vel becomes ONE setpoint, sent when it arrives (crazyflie_ros does the
    same): the command rate is the sender's, 30 Hz from the edge, 50 Hz from the tunnel's
    failsafe, 10 Hz zero thrust while the tunnel unlocks. Nothing is ever re-sent.
  * signs: the firmware packet must be crazyflie_ros's (roll = linear.y, pitch = -linear.x,
    yawrate = angular.z, thrust = uint16 linear.z). cflib negates ``pitch`` itself when it packs
    the packet, so it is called with ``pitch = +linear.x``. Clamps and the refusal of
    non-finite fields are driver.py's (counted; a refused command is not sent and is not a
    substitute for one: silence).
  * unlock: the first packet after the link is up is ``send_setpoint(0, 0, 0, 0)``, which
    releases the firmware's thrust lock (optionally preceded by an arming request for firmware
    built without auto-arming); cmd_vel before that is dropped (``not_connected``).
  * failsafe cut: when ``arbiter/mode`` says ``failsafe:cut`` the driver sends
    ``send_stop_setpoint`` and then refuses every further cmd_vel (``after_cut``) until the
    node is restarted: a drone the failsafe has landed does not take off again by itself.
  * stale cmd_vel: nothing is re-sent, so the firmware's own watchdog sees the silence (level
    attitude after 0.5 s, motors off after 2 s). After ``stale_timeout`` the driver counts and
    reports it; after ``stop_after`` it sends ``send_stop_setpoint`` itself (whatever the
    firmware's watchdog is built with) and, like the firmware after its cut, forwards no
    thrust again until a zero-thrust cmd_vel has re-armed it (``locked``).
  * shutdown: ``send_stop_setpoint``, then the link is closed.
Link quality [%] (cflib's ``link_quality_updated``) and the battery voltage [V] (a log block on
``pm.vbat``) go to the sinks given at construction; non-finite or out-of-range values are
counted drops.
"""
import math
import threading
from dataclasses import dataclass

from paced5g_msgs.params import Params
from paced5g_sim import driver

CUT_MODE = "failsafe:cut"    # paced5g_tunnel.onboard.CommandArbiter.state once the failsafe cut the motors
BATTERY_VARIABLE = "pm.vbat"

IDLE = "idle"                # link not opened yet
CONNECTING = "connecting"
READY = "ready"              # unlocked: cmd_vel flows
LOCKED = "locked"            # stopped after stale cmd_vel: waits for a zero-thrust cmd_vel
CUT = "cut"                  # stopped by the failsafe's cut: final for this process
CLOSED = "closed"            # link lost, failed or closed

COUNTERS = ("sent", "unlock", "stop", "not_connected", "after_cut", "locked", "stale", "stale_stop",
            "bad_link_quality", "bad_battery", "connection_failed", "connection_lost", "send_error")


@dataclass
class CflibDriverParams(Params):
    SECTION = "cflib_driver"

    uri: str = "radio://0/80/2M/E7E7E7E7E7"  # the Crazyflie's address (cfclient's "scan" shows it)
    stale_timeout: float = 0.3     # [s] without cmd_vel: counted and reported, nothing re-sent
    stop_after: float = 2.0        # [s] without cmd_vel: send_stop_setpoint (the firmware cuts at 2 s too)
    battery_period: float = 0.5    # [s] pm.vbat log block period (cflib: 0.01 .. 2.54 s)
    arm: bool = False              # send an arming request before the unlock (firmware without auto-arm)
    check_rate: float = 20.0       # [Hz] the node's staleness check

    def check(self):
        if not self.uri:
            raise ValueError("cflib_driver.uri must not be empty")
        if not 0.0 < self.stale_timeout <= self.stop_after:
            raise ValueError("cflib_driver: need 0 < stale_timeout <= stop_after")
        if not 0.01 <= self.battery_period <= 2.54:
            raise ValueError("cflib_driver.battery_period must be within [0.01, 2.54] s (cflib's log period)")
        if self.check_rate <= 0.0:
            raise ValueError("cflib_driver.check_rate must be positive")


def _ignore(*_):
    pass


class CflibLink:
    """One Crazyflie behind cflib, driven from cmd_vel fields. Thread-safe (cflib calls back from
    its own threads, ROS from its callback threads)."""

    def __init__(self, cf, params, log_config_factory=None, on_link_quality=_ignore, on_battery=_ignore,
                 log=None):
        self.cf = cf
        self.p = params if isinstance(params, CflibDriverParams) else CflibDriverParams.from_dict(params)
        self._log_config_factory = log_config_factory
        self._on_link_quality = on_link_quality
        self._on_battery = on_battery
        self._log = log
        self.state = IDLE
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.command_counts = driver.new_counts()   # driver.py's: accepted, rejected_nonfinite, clamped_*
        self.link_quality = None   # [%]
        self.battery = None        # [V]
        self._t_cmd = None         # monotonic time of the last cmd_vel sent (None: none since the unlock)
        self._stale = False
        self._lock = threading.RLock()
        cf.connected.add_callback(self._connected)
        cf.connection_failed.add_callback(self._failed)
        cf.connection_lost.add_callback(self._lost)
        cf.disconnected.add_callback(self._disconnected)
        cf.link_quality_updated.add_callback(self.link_quality_updated)

    # ---- the link -------------------------------------------------------------------------------
    def open(self):
        with self._lock:
            self.state = CONNECTING
        self.cf.open_link(self.p.uri)

    def _connected(self, uri):
        with self._lock:
            if self.state != CONNECTING:
                return
            if self.p.arm:
                self.cf.platform.send_arming_request(True)
            self.cf.commander.send_setpoint(0.0, 0.0, 0.0, 0)
            self.counts["unlock"] += 1
            self.state = READY
            self._t_cmd = None     # staleness counts from the first cmd_vel: the unlock leaves the motors off
        self._say("info", "connected to %s, thrust unlocked (zero-thrust setpoint sent)", uri)
        self._start_battery_log()

    def _start_battery_log(self):
        if self._log_config_factory is None:
            return
        lc = self._log_config_factory(name="battery", period_in_ms=int(round(self.p.battery_period * 1000.0)))
        lc.add_variable(BATTERY_VARIABLE, "float")
        try:
            self.cf.log.add_config(lc)
            lc.data_received_cb.add_callback(self._log_data)
            lc.start()
        except (KeyError, AttributeError) as e:   # cflib: a variable missing from the firmware's TOC
            self.counts["bad_battery"] += 1
            self._say("warning", "battery log block refused (%s): no battery reading", e)

    def _failed(self, uri, msg):
        with self._lock:
            self.counts["connection_failed"] += 1
            self.state = CLOSED
        self._say("error", "connection to %s failed: %s", uri, msg)

    def _lost(self, uri, msg):
        with self._lock:
            self.counts["connection_lost"] += 1
            self.state = CLOSED
        self._say("error", "connection to %s lost: %s (the firmware watchdog cuts the motors in 2 s)", uri, msg)

    def _disconnected(self, uri):
        with self._lock:
            self.state = CLOSED

    @property
    def closed(self):
        return self.state == CLOSED

    # ---- commands -------------------------------------------------------------------------------
    def on_cmd_vel(self, linear_x, linear_y, linear_z, angular_z, now):
        """One cmd_vel (crazyflie_ros units): sends one setpoint, or counts why not. Returns True if sent."""
        with self._lock:
            sp = driver.cmd_vel_to_setpoint(linear_x, linear_y, linear_z, angular_z, self.command_counts)
            if sp is None:
                return False          # counted in command_counts["rejected_nonfinite"]
            if self.state == CUT:
                self.counts["after_cut"] += 1
                return False
            if self.state == LOCKED:
                if sp.thrust != 0:
                    self.counts["locked"] += 1
                    return False
                self.state = READY
                self._say("info", "zero-thrust cmd_vel: re-armed after the stale stop")
            if self.state != READY:
                self.counts["not_connected"] += 1
                return False
            self._t_cmd = now
            self._stale = False
            # sp is the firmware packet (legacy pitch = -linear.x); cflib negates its pitch argument
            return self._send(sp.roll, -sp.pitch, sp.yawrate, sp.thrust)

    def _send(self, roll, pitch, yawrate, thrust):
        try:
            self.cf.commander.send_setpoint(roll, pitch, yawrate, thrust)
        except Exception as e:   # noqa: BLE001 - a link error must be counted, never kill the node
            self.counts["send_error"] += 1
            self._say("error", "send_setpoint failed: %s", e)
            return False
        self.counts["sent"] += 1
        return True

    def on_mode(self, mode):
        """The onboard arbiter's state (``arbiter/mode``): the failsafe's cut stops the motors for good."""
        if mode != CUT_MODE:
            return
        with self._lock:
            if self.state == CUT:
                return
            was = self.state
            self.state = CUT
            if was in (READY, LOCKED):
                self._stop()
        self._say("warning", "failsafe cut: stop setpoint sent, cmd_vel refused until the node restarts")

    def tick(self, now):
        """The staleness check (call at ``check_rate``); returns "stale" or "stop" when it acts."""
        with self._lock:
            if self.state != READY or self._t_cmd is None:
                return None
            age = now - self._t_cmd
            if age >= self.p.stop_after:
                self.counts["stale_stop"] += 1
                self._stop()
                self.state = LOCKED
                self._say("error", "no cmd_vel for %.2f s: stop setpoint sent; a zero-thrust cmd_vel re-arms", age)
                return "stop"
            if age >= self.p.stale_timeout and not self._stale:
                self._stale = True
                self.counts["stale"] += 1
                self._say("warning", "no cmd_vel for %.2f s: nothing re-sent, the firmware watchdog levels at 0.5 s", age)
                return "stale"
            return None

    @property
    def stale(self):
        return self._stale or self.state == LOCKED

    def _stop(self):
        try:
            self.cf.commander.send_stop_setpoint()
            self.counts["stop"] += 1
        except Exception as e:   # noqa: BLE001
            self.counts["send_error"] += 1
            self._say("error", "send_stop_setpoint failed: %s", e)

    def shutdown(self):
        """Stop the motors (if the link is up) and close the link; idempotent."""
        with self._lock:
            if self.state in (READY, LOCKED):
                self._stop()
            opened = self.state != IDLE
            self.state = CLOSED
        if opened:
            self.cf.close_link()

    # ---- telemetry ------------------------------------------------------------------------------
    def link_quality_updated(self, percentage):
        try:
            q = float(percentage)
        except (TypeError, ValueError):
            q = math.nan
        if not 0.0 <= q <= 100.0:   # NaN fails too
            self.counts["bad_link_quality"] += 1
            return
        self.link_quality = q
        self._on_link_quality(q)

    def _log_data(self, timestamp, data, logconf):
        try:
            v = float(data[BATTERY_VARIABLE])
        except (KeyError, TypeError, ValueError):
            v = math.nan
        if not 0.0 < v < 10.0:   # a 1S LiPo: 3.0-4.2 V; NaN fails too
            self.counts["bad_battery"] += 1
            return
        self.battery = v
        self._on_battery(v)

    def _say(self, level, msg, *args):
        if self._log is not None:
            getattr(self._log, level)(msg, *args)
