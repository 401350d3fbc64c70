"""The fault benchmark's pieces without a flight: hostile messages, the rows, the judging."""
import math

import numpy as np
import pytest

from paced5g_sim import faults
from paced5g_sim.mission import fault_eval as E
from paced5g_sim.mission import faults as F


def odometry(t=1000.25, p=(0.5, 1.0, 1.0)):
    nav = pytest.importorskip("nav_msgs.msg")
    m = nav.Odometry()
    faults.set_stamp(m.header, t)
    m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z = p
    m.pose.pose.orientation.w = 1.0
    return m


def reference(t=1000.0, n=41, dt=1.0 / 30):
    pmsg = pytest.importorskip("paced5g_msgs.msg")
    m = pmsg.ReferenceHorizon(dt=dt, shape="fast_circle")
    faults.set_stamp(m.header, t)
    for i in range(n):
        pt = pmsg.ReferencePoint()
        pt.position.x, pt.position.y, pt.position.z = 0.01 * i, 1.0, 1.0
        m.points.append(pt)
    return m


def test_each_hostile_message_changes_only_what_its_fault_is_about():
    tpl = odometry()
    fut = faults.hostile("future_odometry", tpl, 0, 1000.5)
    assert faults.stamp_of(fut.header) == pytest.approx(1100.5)
    assert fut.pose.pose.position.y == 1.0 and faults.stamp_of(tpl.header) == pytest.approx(1000.25)  # a copy
    far = faults.hostile("far_odometry", tpl, 3, 1000.5)
    assert far.pose.pose.position.x == faults.FAR and faults.stamp_of(far.header) == pytest.approx(1000.5)
    nan = faults.hostile("nan_odometry", tpl, 0, 1000.5)
    assert math.isnan(nan.pose.pose.position.z) and math.isnan(nan.twist.twist.linear.x)
    assert nan.pose.pose.orientation.w == 1.0
    ref = reference()
    fr = faults.hostile("future_reference", ref, 0, 1000.0)
    assert faults.stamp_of(fr.header) == pytest.approx(1100.0) and len(fr.points) == 41
    assert fr.points[0].position.x == pytest.approx(100.0) and ref.points[0].position.x == 0.0
    bad = [faults.hostile("malformed_reference", ref, i, 1000.0) for i in range(5)]
    assert len(bad[0].points) == 3 and math.isnan(bad[1].points[20].position.x)
    assert bad[2].dt == 0.0 and bad[3].dt < 0 and bad[4].points == []
    with pytest.raises(ValueError, match="unknown hostile"):
        faults.hostile("rude", tpl, 0, 0.0)


def test_hostile_messages_still_serialise():
    import io

    for kind, h in faults.HOSTILE.items():
        tpl = odometry() if h.type == "nav_msgs/Odometry" else reference()
        for i in range(h.count):
            buf = io.BytesIO()
            faults.hostile(kind, tpl, i, 1000.0).serialize(buf)
            assert buf.tell() > 0


def test_the_rows_cover_the_issues_table_and_every_edge_process():
    kinds = {r.kind for r in F.ROWS.values()}
    assert kinds == {"none", "inject", "kill", "link", "master", "clock"}
    killed = {r.arg for r in F.ROWS.values() if r.kind == "kill"}
    assert killed == set(F.EDGE_NODES)
    assert {r.arg for r in F.ROWS.values() if r.kind == "inject"} == set(faults.HOSTILE)
    assert sorted(r.arg for r in F.ROWS.values() if r.kind == "clock") == [-0.5, -0.2, 0.5]
    assert len(F.ROWS) == 21
    delay = F.row("delay_step")
    assert F.judged_as(delay) == "delay" and F.duration(delay) == 3.0
    assert F.judged_as(F.row("kill_rosmaster")) == "kill" and F.judged_as(F.row("stall_4s")) == "fly"
    s = F.spec(F.row("clock_behind_0.2"))
    assert s.extra_onboard_args == {"clock_offset": -0.2} and s.mismatch == "realistic" and s.compensation
    assert s.flight_time() == F.FAULT_AT + F.AFTER and F.spec(F.row("kill_mpc")).extra_onboard_args == {}
    with pytest.raises(ValueError, match="unknown fault"):
        F.row("meteor")
    assert F.fault_wall_time({"live_wall_time": 100.0, "events": [{"fault": "x", "wall_time": 111.0}]}) == 111.0
    assert F.fault_wall_time({"live_wall_time": 100.0}) == 110.0


# --- judging, on made-up series -------------------------------------------------------------
DT = E.EVAL_STEP


def flight(err_of_t, t_end=30.0, z_of_t=None, modes=None, cmd=None):
    """A hover at (0, 1, 1) against a constant reference, the truth off by err_of_t(t) along x."""
    t = np.arange(0.0, t_end, DT)
    p = np.zeros((len(t), 3))
    p[:, 1], p[:, 2] = 1.0, 1.0
    p[:, 0] = [err_of_t(x) for x in t]
    if z_of_t is not None:
        p[:, 2] = [z_of_t(x) for x in t]
    refs = [(tr, tr, 1.0 / 30, np.tile([0.0, 1.0, 1.0], (41, 1))) for tr in np.arange(0.0, t_end, 1.0 / 30)]
    return E.FlightData(t=t, p=p, v=np.zeros_like(p), locked=np.zeros(len(t), bool), refs=refs, modes=modes,
                        cmd_onboard=np.arange(0.0, t_end, 1.0 / 30) if cmd is None else cmd)


def test_recovery_deviation_and_rms_of_a_made_up_fault():
    # 30 cm off for 2 s after the fault at 10 s, then 1 cm
    d = flight(lambda t: 0.3 if 10.0 <= t < 12.0 else 0.01)
    m = E.evaluate(d, 4.0, 10.0, 29.99, fault_duration=3.0)
    assert m["max_deviation"] == pytest.approx(0.3) and 0.0 <= m["max_deviation_at"] < 2.0
    assert m["recovery"] == pytest.approx(2.0, abs=2 * DT)
    assert m["rms_after"] == pytest.approx(0.01) and m["rms_before"] == pytest.approx(0.01)
    assert m["rms_during"] == pytest.approx(math.sqrt((2.0 * 0.09 + 1.0 * 1e-4) / 3.0), rel=0.02)
    assert m["floor_contact"] is None and m["failsafe"] is None and m["reference_unknown"] == 0.0
    assert m["reference_jumps"] == []
    assert m["command_gap"] == pytest.approx(1.0 / 30, rel=0.05)
    t = dict((key, (name, met)) for key, name, _, met in E.targets("kill", m))
    assert t == {"floor": ("no floor contact", True), "deviation": ("deviation <= 50 cm", True),
                 "recovery": ("back within 10 cm in 5 s", True)}
    delay = {key: met for key, _, _, met in E.targets("delay", m)}
    assert delay["rms_during"] is False   # 17 cm
    assert delay["delay_follow"] is False and delay["thrust"] is False   # neither /delay nor thrust recorded


def _delay_series(lag_up, lag_down, t_on=10.0, t_off=13.0, t_end=20.0):
    """Loop-backs at 30 Hz, the closed loop 67 ms then 330 ms on [t_on, t_off]; tau_hat a first-order
    lag with the given time constants (up, down), starting once the new level's first sample is in."""
    t = np.arange(0.0, t_end, 1.0 / 30)
    new = np.where((t >= t_on + 0.33) & (t < t_off + 0.067), 0.33, 0.067)
    hat, h, rows = 0.067, 0.067, []
    for ti, x in zip(t, new):
        tc = lag_up if x > 0.2 else lag_down
        h += (x - h) * (1.0 - math.exp(-(1.0 / 30) / tc))
        hat = h
        rows.append((ti, x, hat))
    return np.array(rows)


def test_the_delay_follow_times_and_the_thrust_limits_of_a_made_up_step():
    up, down = E.delay_follow(_delay_series(0.1, 0.1), 10.0, 13.0)
    # within a quarter of the 263 ms step: ln(4) time constants after the first sample, +- a sample
    assert up == pytest.approx(0.1 * math.log(4), abs=0.04) and down == pytest.approx(0.1 * math.log(4), abs=0.04)
    up, down = E.delay_follow(_delay_series(0.1, 2.0), 10.0, 13.0)
    assert up < 0.5 and down is None      # not settled within the 3 s looked at
    assert E.delay_follow(_delay_series(0.1, 0.1)[:10], 10.0, 13.0) == (None, None)   # nothing of the step recorded
    d = flight(lambda t: 0.0)
    d.delay, d.thrust_limits = _delay_series(0.1, 0.1), (0.05, 0.56)
    d.thrust = np.where((d.cmd_onboard > 11.0) & (d.cmd_onboard < 11.5), 0.56, 0.3)
    m = E.evaluate(d, 4.0, 10.0, 19.99, fault_duration=3.0)
    t = {key: met for key, _, _, met in E.targets("delay", m)}
    assert t["delay_follow"] is True and t["thrust"] is True and m["thrust_both_limits"] is False
    d.thrust[(d.cmd_onboard > 12.0) & (d.cmd_onboard < 12.2)] = 0.05       # and now at the lower one too
    assert E.evaluate(d, 4.0, 10.0, 19.99, fault_duration=3.0)["thrust_both_limits"] is True


def test_never_recovered_and_unknown_reference_are_said_so():
    d = flight(lambda t: 0.2 if t >= 10.0 else 0.0)
    m = E.evaluate(d, 4.0, 10.0, 29.99)
    assert m["recovery"] is None and m["rms_after"] is None
    assert [met for _, _, _, met in E.targets("kill", m)] == [True, True, False]
    d.refs = [r for r in d.refs if r[0] < 20.0]          # no reference after 20 s: a horizon of 1.3 s, then unknown
    m = E.evaluate(d, 4.0, 10.0, 29.99)
    assert m["reference_unknown"] == pytest.approx(30.0 - 20.0 - 40 / 30.0, abs=0.1)
    # a respawned generator's first horizon 1.5 m away, replaced after 0.1 s: the reference jumps there and back
    far = np.tile([1.5, 1.0, 1.0], (41, 1))
    d = flight(lambda t: 0.0)
    d.refs = [r if not 15.0 <= r[0] < 15.1 else (r[0], r[1], r[2], far) for r in d.refs]
    m = E.evaluate(d, 4.0, 10.0, 29.99)
    assert m["max_deviation"] == pytest.approx(1.5) and m["max_deviation_at"] == pytest.approx(5.0, abs=0.05)
    assert [(round(t, 1), round(j, 1)) for t, j in m["reference_jumps"]] == [(5.0, 1.5), (5.1, 1.5)]


def test_a_failsafe_landing_is_judged_by_its_distance_from_the_hold_point():
    # the link goes at 10 s: the drone brakes 20 cm along x, holds from 10.5 s, descends from 15 s
    def x(t):
        return 0.0 if t < 10.0 else min(0.2, 0.4 * (t - 10.0))

    def z(t):
        return 1.0 if t < 15.0 else max(0.0, 1.0 - 0.5 * (t - 15.0))

    modes = [(0.0, "unlock"), (1.0, "edge"), (10.25, "failsafe:brake"), (10.5, "failsafe:hold"),
             (15.0, "failsafe:descend")]
    cmd = np.arange(0.0, 10.0, 1.0 / 30)
    d = flight(x, z_of_t=z, modes=modes, cmd=cmd)
    m = E.evaluate(d, 4.0, 10.0, 29.99)
    assert m["failsafe"] is True and m["failsafe_phases"] == ["brake", "descend", "hold"]
    assert m["floor_contact"] == pytest.approx(7.0 - 0.04, abs=0.05)       # z < 2 cm at 16.96 s
    assert m["landing"] == pytest.approx(0.0, abs=0.01) and m["command_gap"] == pytest.approx(20.0, abs=0.1)
    res = E.targets("kill", m)
    assert [(key, met) for key, _, _, met in res] == [("landing", True), ("recovery", False)]
    assert E.targets("fly", m)[0][::3] == ("floor", False)                 # any other row: floor contact


def test_reference_in_effect_is_the_point_due_of_the_newest_horizon():
    pts = np.array([[0.1 * i, 0.0, 1.0] for i in range(10)])
    refs = [(5.0, 5.0, 0.1, pts)]
    r = E.reference_at(refs, [4.9, 5.0, 5.26, 5.9, 6.0])
    assert np.isnan(r[0]).all()                                      # before the first horizon
    assert r[1, 0] == pytest.approx(0.0) and r[2, 0] == pytest.approx(0.3) and r[3, 0] == pytest.approx(0.9)
    assert np.isnan(r[4]).all()                                      # beyond its last point
    with pytest.raises(ValueError):
        E.targets("sideways", {})
