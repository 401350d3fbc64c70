"""Issue #14 in closed loop on the simulator (realistic preset, 67 ms): a drone started at yaw 30 deg
is turned back to mpc.yaw_setpoint (0) by the yaw hold, through the firmware's inverted yaw-rate
sign, and, its tilts rotated into its heading on board, tracks the fast circle as well as at yaw 0."""
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from paced5g_sim.closed_loop import LoopConfig, run  # noqa: E402


def fly(yaw_deg):
    return run(LoopConfig(duration=10.0, settle=4.0, delay_up=0.033, delay_down=0.033, plant="sim",
                          mismatch="realistic", yaw=math.radians(yaw_deg)))


@pytest.fixture(scope="module")
def flights():
    return {deg: fly(deg) for deg in (0.0, 30.0)}


def test_the_yaw_converges_to_the_setpoint(flights):
    r = flights[30.0]
    yaw = np.degrees(r.yaw)
    assert yaw[0] == pytest.approx(30.0, abs=1.0)
    assert np.all(np.abs(yaw[r.t >= 3.0]) < 2.0)        # the hold's time constant is ~0.7 s
    assert yaw.min() > -6.0                             # overshoot below 20 %
    assert np.all(np.abs(np.degrees(flights[0.0].yaw)) < 1.0)


def test_tracking_at_30_deg_is_as_good_as_at_0(flights):
    rms0, rms30 = flights[0.0].metrics["rms"], flights[30.0].metrics["rms"]
    assert not flights[30.0].metrics["diverged"]
    assert rms0 < 0.015 and rms30 < rms0 + 0.001        # [m]: within 1 mm of the yaw-0 flight
    assert flights[30.0].metrics["max_error"] < 0.03
