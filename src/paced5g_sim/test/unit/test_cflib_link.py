"""The cflib driver's core against a fake Crazyflie: unlock, 30 Hz setpoints, signs, stops.

Simulated time throughout (the fake records the test's clock), so rates are exact and no test
sleeps. Where cflib itself is importable, its real ``Commander`` packs the packets and they are
compared byte for byte with what crazyflie_ros sends for the same cmd_vel.
"""
import math
import struct
import threading

import pytest

from paced5g_msgs import crazyflie_cmd as cc
from paced5g_sim import cflib_link as cl
from paced5g_sim.cflib_fake import FakeCrazyflie, FakeLogConfig
from paced5g_tunnel.onboard import CommandArbiter

HOVER_N = 0.027 * 9.81
RATE = 30.0   # the edge's command rate (nmpc Ts)


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Log:
    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda msg, *a: self.lines.append((level, msg % a))


def make(connect=True, toc=("pm.vbat",), **params):
    clock = Clock()
    cf = FakeCrazyflie(connect=connect, toc=toc, clock=clock)
    got = {"quality": [], "battery": []}
    link = cl.CflibLink(cf, cl.CflibDriverParams.from_dict(params), log_config_factory=FakeLogConfig,
                        on_link_quality=got["quality"].append, on_battery=got["battery"].append, log=Log())
    return link, cf, clock, got


def names(cf):
    return [n for _, n, _ in cf.calls]


def test_unlock_is_the_first_setpoint_and_has_zero_thrust():
    link, cf, clock, _ = make(arm=True)
    assert link.on_cmd_vel(0.0, 0.0, 30000.0, 0.0, clock()) is False   # before the link: dropped
    assert link.counts["not_connected"] == 1
    link.open()
    assert names(cf)[:3] == ["open_link", "platform.send_arming_request", "commander.send_setpoint"]
    assert cf.calls[0][2] == ("radio://0/80/2M/E7E7E7E7E7",)
    assert cf.named("platform.send_arming_request") == [(clock(), (True,))]
    assert cf.named("commander.send_setpoint")[0][1] == (0.0, 0.0, 0.0, 0)
    assert link.state == cl.READY and link.counts["unlock"] == 1
    # the battery log block is set up after the unlock, on pm.vbat at the configured period
    assert cf.named("log.add_config") == [(clock(), ("battery", 500, ["pm.vbat"]))]


def test_no_arming_request_by_default_and_nothing_sent_until_connected():
    link, cf, clock, _ = make(connect=False)
    link.open()
    link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, clock())
    assert names(cf) == ["open_link"] and link.counts["not_connected"] == 1
    cf.connected.call("radio://0/80/2M/E7E7E7E7E7")
    assert names(cf) == ["open_link", "commander.send_setpoint", "log.add_config"]


def test_a_slow_connection_is_not_mistaken_for_stale_commands():
    link, cf, clock, _ = make(connect=False)
    link.open()
    clock.t += 5.0                       # TOC download without a cache takes seconds
    cf.connected.call("radio://0/80/2M/E7E7E7E7E7")
    clock.t += 3.0                       # and the tunnel may still be starting
    assert link.tick(clock.t) is None and link.state == cl.READY
    assert link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, clock.t)
    clock.t += 0.31
    assert link.tick(clock.t) == "stale"


def test_setpoints_at_30_hz_one_per_cmd_vel_with_crazyflie_ros_signs_and_units():
    link, cf, clock, _ = make()
    link.open()
    t0 = clock.t
    u = (0.30, math.radians(4.0), math.radians(-6.0), math.radians(10.0))   # F [N], roll, pitch, yaw rate
    f = cc.command_to_twist_fields(*u)
    n = int(2.0 * RATE)
    for k in range(n):
        clock.t = t0 + k / RATE
        assert link.on_cmd_vel(f["linear_x"], f["linear_y"], f["linear_z"], f["angular_z"], clock.t)
        for j in (1, 2):   # the staleness check runs between commands and must never send
            assert link.tick(clock.t + j / (3 * RATE)) is None
    sent = cf.named("commander.send_setpoint")[1:]   # after the unlock
    assert len(sent) == n
    gaps = [b[0] - a[0] for a, b in zip(sent, sent[1:])]
    assert max(gaps) == pytest.approx(1 / RATE) and min(gaps) == pytest.approx(1 / RATE)
    roll, pitch, yawrate, thrust = sent[0][1]
    assert roll == pytest.approx(4.0)          # degrees, cmd_vel linear.y
    assert pitch == pytest.approx(-6.0)        # cflib's argument = +linear.x (cflib negates it in the packet)
    # deg/s, angular.z passed on unchanged as crazyflie_ros does: clockwise positive (the firmware's
    # legacy commander inverts it), so the model's counter-clockwise +10 deg/s goes out as -10
    assert yawrate == f["angular_z"] == pytest.approx(-10.0)
    assert isinstance(thrust, int) and thrust == int(f["linear_z"])
    assert cc.pwm_to_thrust(thrust) == pytest.approx(0.30, rel=1e-3)   # Förster's map, 16-bit command
    assert link.counts["stale"] == 0 and link.counts["sent"] == n


def test_hover_thrust_and_clamps_follow_the_simulators_driver():
    link, cf, clock, _ = make()
    link.open()
    link.on_cmd_vel(45.0, -45.0, 70000.0, 500.0, clock())    # beyond every limit
    roll, pitch, yawrate, thrust = cf.named("commander.send_setpoint")[-1][1]
    assert (roll, pitch, yawrate, thrust) == (-30.0, 30.0, 200.0, 60000)
    link.on_cmd_vel(0.0, 0.0, -5.0, 0.0, clock())             # negative thrust: a zero-thrust setpoint
    assert cf.named("commander.send_setpoint")[-1][1][3] == 0
    hover = cc.command_to_twist_fields(HOVER_N, 0.0, 0.0)["linear_z"]
    assert 30000 < hover < 45000
    assert link.command_counts["clamped_thrust"] == 2 and link.command_counts["clamped_angle"] == 1


@pytest.mark.parametrize("bad", [(math.nan, 0, 30000, 0), (0, math.inf, 30000, 0), (0, 0, math.nan, 0),
                                 (0, 0, 30000, -math.inf), ("x", 0, 0, 0)])
def test_non_finite_cmd_vel_is_a_counted_drop_and_not_a_command(bad):
    link, cf, clock, _ = make()
    link.open()
    assert link.on_cmd_vel(0.0, 0.0, 30000.0, 0.0, clock())
    before = len(cf.calls)
    assert link.on_cmd_vel(*bad, clock()) is False
    assert len(cf.calls) == before
    assert link.command_counts["rejected_nonfinite"] == 1
    clock.t += 0.31                      # a refused command does not refresh the staleness clock
    assert link.tick(clock.t) == "stale"


def test_stale_cmd_vel_is_never_resent_then_stopped_and_rearmed_only_by_zero_thrust():
    link, cf, clock, _ = make()
    link.open()
    t0 = clock.t
    link.on_cmd_vel(1.0, 0.0, 36000.0, 0.0, t0)
    acts = {}
    for k in range(1, 61):               # 3 s of checks at 20 Hz, no cmd_vel
        clock.t = t0 + k / 20.0
        a = link.tick(clock.t)
        if a:
            acts[a] = clock.t - t0
    # at the first 20 Hz check at or after stale_timeout (0.3 s) and stop_after (2.0 s)
    assert 0.3 - 1e-9 <= acts["stale"] <= 0.35 + 1e-9 and 2.0 - 1e-9 <= acts["stop"] <= 2.05 + 1e-9
    assert len(cf.named("commander.send_setpoint")) == 2      # the unlock and the one command: no re-send
    assert [t - t0 for t, _ in cf.named("commander.send_stop_setpoint")] == [pytest.approx(acts["stop"])]
    assert link.state == cl.LOCKED and link.stale
    assert link.on_cmd_vel(0.0, 0.0, 36000.0, 0.0, clock.t) is False and link.counts["locked"] == 1
    assert link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, clock.t) is True        # zero thrust re-arms
    assert link.on_cmd_vel(0.0, 0.0, 36000.0, 0.0, clock.t) is True
    assert link.state == cl.READY and not link.stale


def test_shutdown_sends_the_stop_setpoint_then_closes_the_link():
    link, cf, clock, _ = make()
    link.open()
    link.on_cmd_vel(0.0, 0.0, 36000.0, 0.0, clock())
    link.shutdown()
    assert names(cf)[-2:] == ["commander.send_stop_setpoint", "close_link"]
    link.shutdown()                      # idempotent: nothing more
    assert names(cf).count("commander.send_stop_setpoint") == 1
    assert link.on_cmd_vel(0.0, 0.0, 36000.0, 0.0, clock()) is False


def test_shutdown_before_the_link_is_up_sends_nothing():
    link, cf, clock, _ = make()
    link.shutdown()
    assert cf.calls == []


def fly_tunnel_into_the_cut(link, cf, clock):
    """The onboard tunnel's real arbiter drives the link: its unlock, 1 s of edge commands at 30 Hz,
    then silence with no odometry: failsafe blind for blind_time (2 s), then the cut."""
    arb = CommandArbiter()
    modes = []

    def step(fields):
        if arb.state != (modes[-1] if modes else None):
            modes.append(arb.state)
            link.on_mode(arb.state)
        if fields is not None:
            link.on_cmd_vel(fields["linear_x"], fields["linear_y"], fields["linear_z"], fields["angular_z"], clock.t)
        link.tick(clock.t)

    t0 = clock.t
    for k in range(int(0.5 * 200)):          # unlock: the arbiter's own zero-thrust setpoints at 10 Hz
        clock.t = t0 + k / 200.0
        step(arb.tick(clock.t))
    t1 = clock.t
    for k in range(int(1.0 * RATE)):
        clock.t = t1 + k / RATE
        arb.on_odometry(clock.t, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
        step(arb.on_command(HOVER_N, 0.0, 0.0, 0.0, clock.t))
    t2 = clock.t
    for k in range(1, int(4.0 * 200)):       # edge silent; the arbiter ticks at 200 Hz
        clock.t = t2 + k / 200.0
        step(arb.tick(clock.t))
    return modes


def test_failsafe_cut_sends_the_stop_setpoint_and_refuses_every_later_cmd_vel():
    link, cf, clock, _ = make()
    link.open()
    modes = fly_tunnel_into_the_cut(link, cf, clock)
    assert modes == ["unlock", "edge", "failsafe:blind", "failsafe:cut"]
    stops = cf.named("commander.send_stop_setpoint")
    assert len(stops) == 1
    sent = cf.named("commander.send_setpoint")
    assert all(t <= stops[0][0] for t, _ in sent)                       # nothing after the stop
    blind = [a for t, a in sent if a[3] != 0 and t > sent[0][0]]
    assert len(blind) > 30 + 50                                           # edge commands, then the failsafe's 50 Hz
    assert link.state == cl.CUT and link.counts["after_cut"] > 50        # the cut phase's zero-thrust cmd_vel
    # the edge coming back does not start the motors again
    assert link.on_cmd_vel(0.0, 0.0, 36000.0, 0.0, clock.t) is False
    link.shutdown()
    assert names(cf).count("commander.send_stop_setpoint") == 1 and names(cf)[-1] == "close_link"


def test_link_quality_and_battery_are_published_and_garbage_is_counted():
    link, cf, clock, got = make()
    link.open()
    for q in (87.5, math.nan, 140.0, None):
        cf.link_quality_updated.call(q)
    for v in (3.91, math.nan, -1.0):
        cf.emit_log({"pm.vbat": v})
    cf.emit_log({"pm.state": 0})
    assert got == {"quality": [87.5], "battery": [3.91]}
    assert link.link_quality == 87.5 and link.battery == pytest.approx(3.91)
    assert link.counts["bad_link_quality"] == 3 and link.counts["bad_battery"] == 3


def test_a_firmware_without_pm_vbat_costs_the_battery_reading_not_the_link():
    link, cf, clock, got = make(toc=())
    link.open()
    assert link.state == cl.READY and link.counts["bad_battery"] == 1
    assert link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, clock()) is True


def test_connection_loss_closes_and_drops_later_commands():
    link, cf, clock, _ = make()
    link.open()
    cf.connection_lost.call("radio://0/80/2M/E7E7E7E7E7", "Too many packets lost")
    assert link.closed and link.counts["connection_lost"] == 1
    assert link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, clock()) is False and link.counts["not_connected"] == 1


def test_a_send_error_is_counted_not_raised():
    link, cf, clock, _ = make()
    link.open()

    def boom(*_):
        raise OSError("radio unplugged")

    cf.commander.send_setpoint = boom
    assert link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, clock()) is False and link.counts["send_error"] == 1


@pytest.mark.parametrize("bad", [{"uri": ""}, {"stale_timeout": 0.0}, {"stale_timeout": 3.0},
                                 {"battery_period": 3.0}, {"check_rate": 0.0}, {"speed": 1}])
def test_bad_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        cl.CflibDriverParams.from_dict(bad)


def test_shipped_config_is_the_dataclass_default():
    import os

    import yaml

    from paced5g_sim.paths import config_dir

    with open(os.path.join(config_dir(), "cflib_driver.yaml")) as f:
        shipped = yaml.safe_load(f)["cflib_driver"]
    assert cl.CflibDriverParams.from_dict(shipped) == cl.CflibDriverParams()


def test_cflib_packs_the_same_packet_crazyflie_ros_sends():
    """cflib's real Commander (if installed): the bytes equal crazyflie_ros's for the same cmd_vel."""
    commander = pytest.importorskip("cflib.crazyflie.commander")

    class Wire:
        packets = []

        def send_packet(self, pk):
            self.packets.append(bytes(pk.data))

    wire = Wire()
    cf = FakeCrazyflie()
    cf.commander = commander.Commander(wire)
    link = cl.CflibLink(cf, cl.CflibDriverParams())
    link.open()
    lx, ly, lz, az = 5.0, -3.0, 36123.7, 12.0
    link.on_cmd_vel(lx, ly, lz, az, 0.0)
    # crazyflie_server.cpp cmdVelChanged: roll = linear.y, pitch = -linear.x, yawrate = angular.z,
    # thrust = (uint16) min(max(linear.z, 0), 60000); crazyflie_cpp packs them as <fffH
    assert wire.packets[0] == struct.pack("<fffH", 0.0, -0.0, 0.0, 0)
    assert wire.packets[1] == struct.pack("<fffH", ly, -lx, az, int(lz))
    link.shutdown()
    assert wire.packets[2] == b"\x00"     # the generic commander's TYPE_STOP


def test_real_cflib_without_a_radio_reports_the_failure_and_nothing_is_sent():
    """cflib's own Crazyflie (if installed) on a machine without a Crazyradio: connection_failed
    arrives, the link is closed (the node then exits), commands are counted drops."""
    crtp = pytest.importorskip("cflib.crtp")
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.log import LogConfig

    crtp.init_drivers()
    cf = Crazyflie(rw_cache=None)
    failed = threading.Event()
    cf.connection_failed.add_callback(lambda uri, msg: failed.set())
    link = cl.CflibLink(cf, cl.CflibDriverParams(), log_config_factory=LogConfig, log=Log())
    link.open()
    assert failed.wait(20.0)
    assert link.closed and link.counts["connection_failed"] == 1 and link.counts["unlock"] == 0
    assert link.on_cmd_vel(0.0, 0.0, 0.0, 0.0, 0.1) is False and link.counts["not_connected"] == 1
    link.shutdown()
    assert link.counts["stop"] == 0
