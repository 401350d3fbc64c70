"""The yaw hold (issue #14): the model has no yaw, so the mpc holds ``mpc.yaw_setpoint`` with a P loop
on the yaw rate, from the measured yaw the estimator carries in PredictedState.yaw."""
import math

import numpy as np
import pytest

from paced5g_control.contract import MpcResult
from paced5g_control.estimation_core import StateEstimatorCore
from paced5g_control.mpc_core import MpcCore, ReferenceInput, StateInput, state_input
from paced5g_control.odometry import OdometrySample
from paced5g_control.params import ModelParams, MpcConfig, NmpcConfig
from paced5g_control.trajectory import make_shape, sample_horizon
from paced5g_control.yaw_hold import wrap, yaw_rate_command

MODEL = ModelParams()
NMPC = NmpcConfig(horizon=20)
SHAPE = make_shape({"shape": "hover"})
RATE_MAX = math.radians(200.0)


@pytest.mark.parametrize("yaw, setpoint, expected", [
    (0.3, 0.0, -0.45),                          # counter-clockwise of the setpoint: turn clockwise
    (-0.3, 0.0, 0.45),
    (0.0, 1.0, 1.5),
    (math.radians(170.0), math.radians(-170.0), 1.5 * math.radians(20.0)),   # the short way, across +-pi
    (math.radians(-170.0), math.radians(170.0), -1.5 * math.radians(20.0)),
    (0.0, 0.0, 0.0),
])
def test_the_p_loop_turns_toward_the_setpoint_the_short_way(yaw, setpoint, expected):
    assert yaw_rate_command(yaw, setpoint, 1.5, RATE_MAX) == pytest.approx(expected)


def test_the_rate_is_clamped_to_what_the_driver_allows_and_nan_is_no_turn():
    assert yaw_rate_command(3.0, 0.0, 10.0, RATE_MAX) == pytest.approx(-RATE_MAX)
    assert yaw_rate_command(-3.0, 0.0, 10.0, RATE_MAX) == pytest.approx(RATE_MAX)
    assert yaw_rate_command(math.nan, 0.0, 1.5, RATE_MAX) == 0.0
    assert wrap(math.pi) == pytest.approx(-math.pi) and wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


@pytest.mark.parametrize("bad", [{"yaw_setpoint": 4.0}, {"yaw_gain": -1.0}, {"yaw_rate_max": 0.0},
                                 {"yaw_rate_max": math.radians(250.0)}])
def test_bad_yaw_parameters_are_clear_errors(bad):
    with pytest.raises(ValueError, match="yaw"):
        MpcConfig.from_dict(bad)


def step(core, yaw, made_at=1.0):
    ref = ReferenceInput(made_at, NMPC.Ts, *sample_horizon(SHAPE, made_at, NMPC.Ts, 36))
    x = np.r_[SHAPE(made_at)[0], np.zeros(5)]
    core.on_reference(ref, made_at)
    core.on_state(StateInput(x, 0.0, made_at - 0.03, made_at, made_at, True, "rollout", None, 0.0, False, yaw),
                  made_at)
    req, _ = core.prepare(made_at + 0.001)
    u = MODEL.hover_input()
    out = core.finish(MpcResult(True, u, "test", "ok", u_plan=np.tile(u, (NMPC.horizon, 1)),
                                predicted_positions=np.zeros((NMPC.horizon + 1, 3))) if req is not None else None)
    return out, core.yaw_rate_sent


def test_the_mpc_sends_the_hold_from_the_states_yaw_at_its_setpoint():
    core = MpcCore(MpcConfig.from_dict({"yaw_setpoint": 0.5}), NMPC, MODEL)
    out, r = step(core, 0.2)
    assert out.u is not None and r == pytest.approx(1.5 * 0.3)
    core0 = MpcCore(MpcConfig.from_dict({"yaw_gain": 0.0}), NMPC, MODEL)
    assert step(core0, 0.2)[1] == 0.0


def test_no_fresh_state_no_turn():
    core = MpcCore(MpcConfig(), NMPC, MODEL)
    step(core, 0.4)
    assert core.yaw_rate_sent != 0.0
    core.prepare(5.0)                         # the state is seconds old: stale, fallback
    core.finish(None)
    assert core.yaw_rate_sent == 0.0


def test_a_non_finite_yaw_makes_the_state_invalid():
    core = MpcCore(MpcConfig(), NMPC, MODEL)
    x = np.r_[SHAPE(1.0)[0], np.zeros(5)]
    assert not core.on_state(StateInput(x, 0.0, 0.97, 1.0, 1.0, True, "rollout", None, 0.0, False, math.nan), 1.0)
    assert core.counters["state_invalid"] == 1


def test_the_estimator_carries_the_measured_yaw_to_the_mpc():
    est = StateEstimatorCore(MODEL)
    est.on_uav_odometry(OdometrySample(1.0, np.array([0.0, 0.0, 0.8]), np.zeros(3), 0.0, 0.0, 0.7, True), 1.03)
    pred = est.predict_uav(1.04)
    assert pred.active and pred.yaw == pytest.approx(0.7)
    assert state_input(pred, 1.04).yaw == pytest.approx(0.7)
    assert est.predict_obstacle(1.04).yaw == 0.0


def test_the_messages_carry_yaw_and_the_yaw_rate():
    mpc_ros = pytest.importorskip("paced5g_control.mpc_ros")
    estimator_ros = pytest.importorskip("paced5g_control.estimator_ros")
    rospy = pytest.importorskip("rospy")
    from io import BytesIO

    from paced5g_msgs.msg import ControlStamped, PredictedState

    def wire(m, cls):
        buf = BytesIO()
        m.serialize(buf)
        return cls().deserialize(buf.getvalue())

    est = StateEstimatorCore(MODEL)
    est.on_uav_odometry(OdometrySample(1.0, np.array([0.0, 0.0, 0.8]), np.zeros(3), 0.0, 0.0, -2.0, True), 1.03)
    m = estimator_ros.fill_prediction(estimator_ros.prediction_msg(), est.predict_uav(1.04), rospy.Time.from_sec(1.04),
                                      rospy.Time.from_sec(1.0))
    back = wire(m, PredictedState)
    assert back.yaw == pytest.approx(-2.0) and mpc_ros.state_from_msg(back).yaw == pytest.approx(-2.0)
    c = wire(mpc_ros.command_msg(MODEL.hover_input(), 0, 1, 1.05, NMPC.Ts, 0, 0.25), ControlStamped)
    assert c.yaw_rate == pytest.approx(0.25)
