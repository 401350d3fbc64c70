"""Issue #13 item 6 at the arbiter: a huge yaw rate is flown clamped, a NaN one never reaches cmd_vel."""
import math

import pytest

from paced5g_msgs import crazyflie_cmd as cf
from paced5g_tunnel.onboard import NON_FINITE, CommandArbiter

HOVER = 0.027 * 9.81


def test_a_yaw_rate_of_1e9_is_flown_at_the_limit():
    arb = CommandArbiter(10.0, {})
    f = arb.on_command(HOVER, 0.0, 0.0, 1e9, 0.0)
    assert f is not None and f["angular_z"] == -cf.YAW_RATE_MAX_DEG   # counter-clockwise: negative (#14)
    assert all(math.isfinite(v) for v in f.values())


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_a_non_finite_yaw_rate_is_refused_and_never_flown(bad):
    arb = CommandArbiter(10.0, {})
    assert arb.on_command(HOVER, 0.0, 0.0, 0.1, 0.0) is not None
    assert arb.on_command(HOVER, 0.0, 0.0, bad, 0.02) is None
    assert arb.last_refusal == NON_FINITE and arb.refusals[NON_FINITE] == 1 and arb.commands == 1
