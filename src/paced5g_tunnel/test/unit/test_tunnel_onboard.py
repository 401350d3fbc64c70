"""The onboard arbiter and the edge's health: OPTIMAL and DEGRADED are flown, BLIND is silence
(paced5g_tunnel.onboard; freshness in test_tunnel_onboard_freshness.py)."""
import pytest
from tunnel_testlib import load_params

from paced5g_msgs import crazyflie_cmd as cf
from paced5g_msgs.modes import HEALTH_BLIND, HEALTH_DEGRADED, HEALTH_OPTIMAL
from paced5g_tunnel.config import TunnelConfig
from paced5g_tunnel.failsafe import BRAKE, HOLD, FailsafeParams
from paced5g_tunnel.freshness import FreshnessParams
from paced5g_tunnel.onboard import BLIND, EDGE, FAILSAFE, IDLE, UNKNOWN_HEALTH, UNLOCK, CommandArbiter

HOVER = 0.027 * 9.81
TS = 1.0 / 30.0


def stream(arb, t0, t1, health, odom=(0.0, 0.0, 1.0)):
    """Commands every TS of ``health`` from t0 to t1, the arbiter ticked at 50 Hz in between and
    fed still odometry at ``odom``. Returns [(t, state)] after each event and the fields flown."""
    states, flown, t_cmd, t_tick = [], [], t0, t0
    while min(t_cmd, t_tick) < t1 - 1e-9:
        if t_tick <= t_cmd:
            arb.on_odometry(t_tick, odom, (0.0, 0.0, 0.0))
            arb.tick(t_tick)
            states.append((t_tick, arb.state))
            t_tick += 0.02
        else:
            f = arb.on_command(HOVER, 0.01, -0.02, 0.0, t_cmd, health=health)
            if f is not None:
                flown.append(f)
            states.append((t_cmd, arb.state))
            t_cmd += TS
    return states, flown


def test_degraded_commands_are_flown_like_optimal_ones():
    arb = CommandArbiter(10.0, {})
    _, flown = stream(arb, 0.0, 1.0, HEALTH_OPTIMAL)
    _, flown_d = stream(arb, 1.0, 3.0, HEALTH_DEGRADED)
    assert len(flown) == 30 and len(flown_d) == 60 and arb.mode == EDGE
    assert flown_d[-1] == cf.command_to_twist_fields(HOVER, 0.01, -0.02, 0.0)
    assert arb.refused == 0 and arb.commands == 90


def test_a_blind_stream_is_silence_the_failsafe_engages_after_the_timeout():
    arb = CommandArbiter(10.0, {"timeout": 0.25})
    stream(arb, 0.0, 1.0, HEALTH_OPTIMAL)
    t_last = 29 * TS
    states, flown = stream(arb, 1.0, 4.0, HEALTH_BLIND)
    assert flown == [] and arb.refusals == {BLIND: 90} and arb.commands == 30
    engaged = next(t for t, s in states if s.startswith(FAILSAFE))
    assert 0.25 < engaged - t_last <= 0.25 + 0.02 + 1e-9               # timeout after the last FLOWN one
    assert all(s.startswith(FAILSAFE) for t, s in states if t >= engaged)   # a blind command never releases it
    assert arb.state == "failsafe:" + arb.failsafe.phase
    assert arb.on_command(HOVER, 0.0, 0.0, 0.0, 4.0, health=HEALTH_DEGRADED) is not None
    assert arb.mode == EDGE and arb.failsafe.phase is None


def test_blind_before_the_first_command_keeps_the_unlock():
    arb = CommandArbiter(10.0, {})
    states, flown = stream(arb, 0.0, 1.0, HEALTH_BLIND)
    assert flown == [] and {s for _, s in states} == {UNLOCK} and arb.refusals == {BLIND: 30}


def test_an_unknown_health_is_refused():
    arb = CommandArbiter(10.0, {})
    assert arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.0, health=7) is None
    assert arb.last_refusal == UNKNOWN_HEALTH and arb.mode == UNLOCK
    assert arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.1) is not None and arb.last_refusal is None


def test_state_labels_follow_every_transition():
    arb = CommandArbiter(10.0, {})
    assert arb.state == UNLOCK
    arb.on_odometry(0.0, (0.0, 0.0, 1.0), (0.5, 0.0, 0.0))             # moving: the failsafe brakes first
    arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.0)
    assert arb.state == EDGE
    arb.on_odometry(0.26, (0.1, 0.0, 1.0), (0.5, 0.0, 0.0))
    arb.tick(0.26)
    assert arb.state == "failsafe:" + BRAKE
    arb.on_odometry(0.3, (0.12, 0.0, 1.0), (0.01, 0.0, 0.0))
    arb.tick(0.3)
    assert arb.state == "failsafe:" + HOLD
    off = CommandArbiter(10.0, {"enabled": False})
    off.on_command(HOVER, 0.0, 0.0, 0.0, 0.0)
    off.tick(0.3)
    assert off.state == IDLE


@pytest.mark.parametrize("health", [HEALTH_BLIND, 7])
def test_refused_commands_do_not_feed_the_hover_estimate(health):
    arb = CommandArbiter(10.0, {})
    arb.on_command(HOVER, 0.0, 0.0, 0.0, 0.0)
    for k in range(1, 60):
        arb.on_command(1.3 * HOVER, 0.0, 0.0, 0.0, k * TS, health=health)
    assert arb.failsafe.hover == pytest.approx(HOVER)


def test_the_shipped_onboard_settings_are_the_defaults():
    cfg = TunnelConfig.from_dict(load_params("onboard"))
    assert FailsafeParams.from_dict(cfg.failsafe) == FailsafeParams()
    assert FreshnessParams.from_dict(cfg.freshness) == FreshnessParams()
    assert cfg.clock_offset == 0.0 and set(cfg.freshness) == {"enabled", "window", "max_age", "resync_after"}
