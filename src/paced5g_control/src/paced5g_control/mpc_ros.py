"""Conversions between paced5g_msgs and the ROS-free MPC core (used by the mpc and optimizer nodes).

Needs the generated message modules (genpy) but no master: importable wherever the workspace
is built. Times are converted to float seconds on the way in and back on the way out.
"""
import collections
import math

import numpy as np
import rospy
from geometry_msgs.msg import Point, Vector3

from paced5g_control.mpc_core import ReferenceInput, StateInput
from paced5g_control.solver_guard import MpcRequest, MpcResult
from paced5g_msgs.msg import ControlStamped, MpcDiagnostics, PredictedState, ReferencePoint
from paced5g_msgs.srv import SolveMpcRequest, SolveMpcResponse

FRAME = "world"


def _sec(t):
    return t.to_sec()


def _time(s):
    """Float seconds (or a genpy/rospy Time, passed through) -> rospy.Time."""
    if hasattr(s, "to_sec"):
        return s
    return rospy.Time.from_sec(max(0.0, float(s)))


def _xyz(v):
    return [v.x, v.y, v.z]


def state_from_msg(msg):
    """PredictedState -> StateInput (UAV: x has 8 entries, [p, v, roll, pitch])."""
    x = np.array(_xyz(msg.position) + _xyz(msg.velocity) + [msg.roll, msg.pitch], dtype=float)
    return StateInput(x, float(msg.tau), _sec(msg.measurement_stamp), _sec(msg.measurement_received),
                      _sec(msg.header.stamp), bool(msg.active), msg.predictor)


def reference_from_msg(msg):
    pts = msg.points
    return ReferenceInput(_sec(msg.header.stamp), float(msg.dt),
                          np.array([_xyz(p.position) for p in pts], dtype=float).reshape(-1, 3),
                          np.array([_xyz(p.velocity) for p in pts], dtype=float).reshape(-1, 3),
                          np.array([_xyz(p.acceleration) for p in pts], dtype=float).reshape(-1, 3))


def _state_msg(st, x, active):
    m = PredictedState()
    m.header.frame_id = FRAME
    if st is not None:
        m.header.stamp = _time(st.made_at)
        m.measurement_stamp = _time(st.measurement_stamp)
        m.measurement_received = _time(st.measurement_received)
        m.tau = float(st.tau)
        m.predictor = st.predictor
    m.position = Point(*x[0:3])
    m.velocity = Vector3(*x[3:6])
    if len(x) >= 8:
        m.roll, m.pitch = float(x[6]), float(x[7])
    m.active = bool(active)
    return m


def request_to_msg(req, stamp, state, obstacle, t_x, Ts):
    """MpcRequest (from MpcCore.prepare) -> SolveMpcRequest; the reference is stamped at t_x."""
    m = SolveMpcRequest()
    m.header.stamp = _time(stamp)
    m.header.frame_id = FRAME
    m.seq = int(req.seq)
    m.uav = _state_msg(state, req.x0, True)
    if req.obstacle_active:
        m.obstacle = _state_msg(obstacle, np.r_[req.obstacle_pos, req.obstacle_vel], True)
    else:
        m.obstacle = _state_msg(None, np.zeros(6), False)
    m.reference.header.stamp = _time(t_x)
    m.reference.header.frame_id = FRAME
    m.reference.dt = float(Ts)
    m.reference.shape = "aligned"
    m.reference.points = [ReferencePoint(Point(*p), Vector3(*v), Vector3(*a))
                          for p, v, a in zip(req.ref_pos, req.ref_vel, req.ref_acc)]
    m.u_prev = [] if req.u_prev is None else [float(u) for u in req.u_prev]
    m.time_budget = float(req.time_budget)
    return m


def request_from_msg(m):
    """SolveMpcRequest -> MpcRequest. An inactive UAV state becomes a NaN x0 (rejected, counted)."""
    x0 = np.array(_xyz(m.uav.position) + _xyz(m.uav.velocity) + [m.uav.roll, m.uav.pitch], dtype=float)
    if not m.uav.active:
        x0[:] = math.nan
    pts = m.reference.points
    req = MpcRequest(x0=x0,
                     ref_pos=np.array([_xyz(p.position) for p in pts], dtype=float).reshape(-1, 3),
                     ref_vel=np.array([_xyz(p.velocity) for p in pts], dtype=float).reshape(-1, 3),
                     ref_acc=np.array([_xyz(p.acceleration) for p in pts], dtype=float).reshape(-1, 3),
                     u_prev=np.array(m.u_prev, dtype=float) if len(m.u_prev) else None,
                     compensated=m.uav.predictor != "none", seq=int(m.seq), time_budget=float(m.time_budget))
    if m.obstacle.active:
        req.obstacle_active = True
        req.obstacle_pos = np.array(_xyz(m.obstacle.position), dtype=float)
        req.obstacle_vel = np.array(_xyz(m.obstacle.velocity), dtype=float)
    return req


def command_msg(u, mode, seq, stamp, duration):
    c = ControlStamped()
    c.header.stamp = _time(stamp)
    c.header.frame_id = FRAME
    c.seq = int(seq)
    c.thrust, c.roll, c.pitch = (float(v) for v in u)
    c.yaw_rate = 0.0
    c.duration = float(duration)
    c.mode = int(mode)
    return c


def counters_into(msg, counters, prefix=""):
    for k, v in counters.items():
        msg.counter_names.append(prefix + k)
        msg.counter_values.append(int(v))


def diagnostics_msg(res, stamp, seq, tau=0.0, reference_offset=0.0):
    """MpcDiagnostics of an MpcResult (``res`` None: a step without an optimizer answer)."""
    d = MpcDiagnostics()
    d.header.stamp = _time(stamp)
    d.header.frame_id = FRAME
    d.seq = int(seq)
    d.tau, d.reference_offset = float(tau), float(reference_offset)
    d.min_obstacle_distance = math.inf
    if res is None:
        return d
    d.solver, d.status, d.success, d.mode = res.solver, res.status, bool(res.success), int(res.mode)
    d.iterations, d.solve_time = int(res.iterations), float(res.solve_time)
    d.cost = float(res.cost)
    d.obstacle_violation, d.min_obstacle_distance = float(res.obstacle_violation), float(res.min_obstacle_distance)
    if res.predicted_positions is not None:
        d.predicted_positions = [Point(*p) for p in np.asarray(res.predicted_positions, float).reshape(-1, 3)]
    return d


def response_msg(res, req_msg, Ts):
    """SolveMpcResponse of the optimizer's MpcResult for the request ``req_msg``."""
    r = SolveMpcResponse()
    r.command = command_msg(res.u, res.mode, req_msg.seq, req_msg.header.stamp, Ts)
    r.diagnostics = diagnostics_msg(res, req_msg.header.stamp, req_msg.seq, req_msg.uav.tau)
    if res.reason:
        r.diagnostics.status = "%s (%s)" % (res.reason, res.status)
    counters_into(r.diagnostics, res.counters)
    r.u_plan = [] if res.u_plan is None else [float(v) for v in np.asarray(res.u_plan, float).reshape(-1)]
    return r


def result_from_response(r):
    """SolveMpcResponse -> MpcResult (what MpcCore.finish takes)."""
    c, d = r.command, r.diagnostics
    plan = np.array(r.u_plan, dtype=float).reshape(-1, 3) if len(r.u_plan) % 3 == 0 and len(r.u_plan) else None
    pos = np.array([_xyz(p) for p in d.predicted_positions], dtype=float).reshape(-1, 3) \
        if d.predicted_positions else None
    return MpcResult(np.array([c.thrust, c.roll, c.pitch], dtype=float), int(c.mode), d.solver, d.status,
                     bool(d.success), int(d.iterations), float(d.solve_time), 0.0, float(d.cost),
                     float(d.obstacle_violation), float(d.min_obstacle_distance), pos, plan,
                     counters=collections.OrderedDict(zip(d.counter_names, d.counter_values)))
