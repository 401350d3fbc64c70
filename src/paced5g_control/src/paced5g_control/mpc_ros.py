"""Conversions between paced5g_msgs and the ROS-free MPC core (used by the mpc and optimizer nodes).

Needs the generated message modules (genpy) but no master: importable wherever the workspace
is built. Times are converted to float seconds on the way in and back on the way out. The
SolveMpc service carries flat row-major float64 arrays (one block each way instead of 61
reference points and their sub-messages); both nodes use it through :data:`SOLVE_MPC`, the
service with rospy.numpy_msg's request and response classes, whose arrays go on the wire as one
block copy from numpy and come off it as numpy views of the received bytes (no per-element
Python floats either way; the same wire format, so either side may use the plain classes).
:func:`reference_from_bytes` reads a serialised ReferenceHorizon straight into arrays (the
genpy message is a tree of 4 objects per point). :class:`OptimizerClient` is the mpc's side of
the service.
"""
import math
import struct
import threading
import time
import warnings

import numpy as np
import rospy

from paced5g_control.bounded_call import BoundedCall
from paced5g_control.contract import MpcRequest, MpcResult
from paced5g_control.model import NU, NX
from paced5g_control.mpc_core import ReferenceInput, StateInput
from paced5g_control.obstacle_selection import ObstacleInput, ObstacleSet
from paced5g_msgs.msg import ControlStamped, MpcDiagnostics, ReferenceHorizon
from paced5g_msgs.srv import SolveMpc, SolveMpcRequest, SolveMpcResponse

FRAME = "world"

# rospy.numpy_msg's generated code writes arrays with ndarray.tostring (gone in NumPy 2): the plain
# classes there, with list conversions.
NUMPY_WIRE = hasattr(np.ndarray, "tostring")


def _numpy_service():
    if not NUMPY_WIRE:
        return SolveMpc
    from rospy.numpy_msg import numpy_msg

    return type("SolveMpcNumpy", (), {"_type": SolveMpc._type, "_md5sum": SolveMpc._md5sum,
                                      "_request_class": numpy_msg(SolveMpcRequest),
                                      "_response_class": numpy_msg(SolveMpcResponse)})


SOLVE_MPC = _numpy_service()                 # the service class both nodes use
# NumPy >= 1.19 warns on every tostring of those generated classes (ignored by default, still a call)
warnings.filterwarnings("ignore", message=r"tostring\(\) is deprecated", category=DeprecationWarning)
Request, Response = SOLVE_MPC._request_class, SOLVE_MPC._response_class


def _sec(t):
    return t.to_sec()


def _time(s):
    """Float seconds (or a genpy/rospy Time, passed through) -> rospy.Time."""
    if hasattr(s, "to_sec"):
        return s
    return rospy.Time.from_sec(max(0.0, float(s)))


def _xyz(v):
    return [v.x, v.y, v.z]


_EMPTY = np.zeros(0)


def _flat(a):
    """An array as the list of floats a float64[] field takes (empty for None)."""
    return [] if a is None else np.asarray(a, dtype=float).reshape(-1).tolist()


def _wire(a):
    """An array as a float64[] field of the :data:`SOLVE_MPC` classes: a flat float64 numpy array
    (with NUMPY_WIRE), else a list."""
    if not NUMPY_WIRE:
        return _flat(a)
    return _EMPTY if a is None else np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


def _rows(values, width):
    """A float64[] field as an (n, width) array, or None when it is empty or not whole rows."""
    if not len(values) or len(values) % width:
        return None
    return np.asarray(values, dtype=float).reshape(-1, width)


def state_from_msg(msg):
    """PredictedState -> StateInput (UAV: x has 8 entries, [p, v, roll, pitch])."""
    x = np.array(_xyz(msg.position) + _xyz(msg.velocity) + [msg.roll, msg.pitch], dtype=float)
    return StateInput(x, float(msg.tau), _sec(msg.measurement_stamp), _sec(msg.measurement_received),
                      _sec(msg.header.stamp), bool(msg.active), msg.predictor, np.array(_xyz(msg.disturbance)),
                      float(msg.clock_offset), bool(msg.clock_synced), float(msg.yaw))


def obstacles_from_msg(msg):
    """PredictedObstacles -> ObstacleSet (made_at: header.stamp; each obstacle's [p, v], its
    sigmas, and active = state.active: only those are avoided)."""
    return ObstacleSet(_sec(msg.header.stamp), tuple(
        ObstacleInput(int(o.id), np.array(_xyz(o.state.position) + _xyz(o.state.velocity), dtype=float),
                      float(o.position_sigma), float(o.velocity_sigma), bool(o.state.active))
        for o in msg.obstacles))


def reference_from_msg(msg):
    """ReferenceHorizon (the topic, one ReferencePoint per sample) -> ReferenceInput."""
    pva = np.array([_xyz(p.position) + _xyz(p.velocity) + _xyz(p.acceleration) for p in msg.points],
                   dtype=float).reshape(-1, 9)
    return ReferenceInput(_sec(msg.header.stamp), float(msg.dt), pva[:, 0:3], pva[:, 3:6], pva[:, 6:9])


# The ReferenceHorizon layout reference_from_bytes reads (Header, float64 dt, string shape, then
# per point 9 float64: position, velocity, acceleration); another definition takes the genpy path.
REFERENCE_MD5 = "800cc5db38d1bdcea562bf8d91817a67"
_HEADER = struct.Struct("<4I")          # seq, stamp secs, nsecs, len(frame_id)
_F8 = struct.Struct("<d")
_U4 = struct.Struct("<I")


def reference_from_bytes(buf):
    """A serialised ReferenceHorizon (the bytes of a rospy.AnyMsg) -> (ReferenceInput, stamp as
    genpy Time secs/nsecs pair), the same numbers as :func:`reference_from_msg` without building
    its genpy objects. Raises ValueError on bytes that are not one whole ReferenceHorizon."""
    if ReferenceHorizon._md5sum != REFERENCE_MD5:
        msg = ReferenceHorizon().deserialize(buf)
        return reference_from_msg(msg), (msg.header.stamp.secs, msg.header.stamp.nsecs)
    try:
        _seq, secs, nsecs, n = _HEADER.unpack_from(buf, 0)
        off = _HEADER.size + n
        dt = _F8.unpack_from(buf, off)[0]
        off += 8
        off += 4 + _U4.unpack_from(buf, off)[0]
        m = _U4.unpack_from(buf, off)[0]
        off += 4
    except struct.error as e:
        raise ValueError("ReferenceHorizon: %s" % e) from None
    if off + 72 * m != len(buf):
        raise ValueError("ReferenceHorizon: %d bytes for %d points, expected %d" % (len(buf), m, off + 72 * m))
    pva = np.frombuffer(buf, dtype="<f8", count=9 * m, offset=off).reshape(m, 9)
    stamp = float(secs) + float(nsecs) / 1e9          # genpy's Time.to_sec
    return ReferenceInput(stamp, float(dt), pva[:, 0:3], pva[:, 3:6], pva[:, 6:9]), (secs, nsecs)


def request_to_msg(req, stamp):
    """MpcRequest (from MpcCore.prepare) -> SolveMpcRequest (:data:`SOLVE_MPC`'s) stamped
    ``stamp``: the command's own rospy.Time (passed through, so the two stamps are equal to the
    nanosecond), or float seconds [s edge]."""
    m = Request()
    m.header.stamp = _time(stamp)
    m.header.frame_id = FRAME
    m.seq = int(req.seq)
    m.x0 = _wire(req.x0)
    m.compensated = bool(req.compensated)
    m.reference = _wire(np.hstack([np.asarray(a, dtype=float).reshape(-1, 3)
                                   for a in (req.ref_pos, req.ref_vel, req.ref_acc)]))
    m.obstacles = _wire(req.obstacles)
    m.u_prev = _wire(req.u_prev)
    m.time_budget = float(req.time_budget)
    m.disturbance = _wire(req.disturbance)
    return m


def request_from_msg(m):
    """SolveMpcRequest -> MpcRequest. Arrays of the wrong size become NaN (rejected and counted
    by the optimizer as an invalid state, reference or obstacle: obstacles not in whole rows of
    7 are one NaN row)."""
    x0 = np.asarray(m.x0, dtype=float) if len(m.x0) == NX else np.full(NX, math.nan)
    ref = _rows(m.reference, 9)
    if ref is None:
        ref = np.full((1, 9), math.nan)
    req = MpcRequest(x0=x0, ref_pos=ref[:, 0:3], ref_vel=ref[:, 3:6], ref_acc=ref[:, 6:9],
                     u_prev=np.asarray(m.u_prev, dtype=float) if len(m.u_prev) else None,
                     compensated=bool(m.compensated), seq=int(m.seq), time_budget=float(m.time_budget),
                     disturbance=np.asarray(m.disturbance, dtype=float) if len(m.disturbance) else None)
    if len(m.obstacles):
        rows = _rows(m.obstacles, 7)
        req.obstacles = rows if rows is not None else np.full((1, 7), math.nan)
    return req


def response_msg(res):
    """SolveMpcResponse (:data:`SOLVE_MPC`'s) of the optimizer's MpcResult."""
    r = Response()
    r.solved = bool(res.solved)
    r.u = _wire(res.u)
    r.u_plan = _wire(res.u_plan)
    r.predicted_positions = _wire(res.predicted_positions)
    r.solver, r.status, r.reason = res.solver, res.status, res.reason
    r.iterations = int(res.iterations)
    r.solve_time, r.cpu_time, r.cost = float(res.solve_time), float(res.cpu_time), float(res.cost)
    r.obstacle_violation, r.min_obstacle_distance = float(res.obstacle_violation), float(res.min_obstacle_distance)
    return r


def result_from_response(r):
    """SolveMpcResponse -> MpcResult (what MpcCore.finish takes; the counters stay with the
    optimizer, which publishes them itself)."""
    u = np.asarray(r.u, dtype=float) if len(r.u) == NU else None
    return MpcResult(solved=bool(r.solved), u=u, solver=r.solver, status=r.status, reason=r.reason,
                     iterations=int(r.iterations), solve_time=float(r.solve_time), cpu_time=float(r.cpu_time),
                     cost=float(r.cost), obstacle_violation=float(r.obstacle_violation),
                     min_obstacle_distance=float(r.min_obstacle_distance),
                     predicted_positions=_rows(r.predicted_positions, 3), u_plan=_rows(r.u_plan, NU))


def command_msg(u, mode, seq, stamp, duration, health, yaw_rate=0.0):
    """ControlStamped of one MpcCore.finish output (onboard_stamp stays zero: the drone writes it);
    ``yaw_rate`` [rad/s, ENU] the yaw hold's."""
    c = ControlStamped()
    c.header.stamp = _time(stamp)
    c.header.frame_id = FRAME
    c.seq = int(seq)
    c.thrust, c.roll, c.pitch = (float(v) for v in u)
    c.yaw_rate = float(yaw_rate)
    c.duration = float(duration)
    c.mode = int(mode)
    c.health = int(health)
    return c


def diagnostics_msg(res, stamp, seq, mode, tau=0.0, reference_offset=0.0, predicted=None, health=0, plan_age=0.0):
    """MpcDiagnostics of one step: the command's ``mode`` and ``health``, the age of the plan
    behind it, the optimizer's MpcResult (None: the step had no answer) and the ``predicted``
    positions (K, 3) behind the command sent."""
    d = MpcDiagnostics()
    d.header.stamp = _time(stamp)
    d.header.frame_id = FRAME
    d.seq, d.mode, d.health, d.plan_age = int(seq), int(mode), int(health), float(plan_age)
    d.tau, d.reference_offset = float(tau), float(reference_offset)
    d.min_obstacle_distance = math.inf
    d.predicted_positions = _flat(predicted)
    if res is None:
        return d
    d.solver, d.success = res.solver, bool(res.solved)
    d.status = "%s (%s)" % (res.reason, res.status) if res.reason else res.status
    d.iterations, d.solve_time, d.cost = int(res.iterations), float(res.solve_time), float(res.cost)
    d.obstacle_violation, d.min_obstacle_distance = float(res.obstacle_violation), float(res.min_obstacle_distance)
    return d


class OptimizerClient:
    """The mpc's calls of ``optimizer/solve``: one persistent connection, dropped after any failure
    and re-made by the next call (which looks the service up again, so a respawned optimizer is
    used from the first call after it has registered); every call bounded by
    bounded_call.BoundedCall (late: "timeout", then "busy"; hung past ``abandon_after``:
    abandoned, the connection closed, a fresh one at once)."""

    def __init__(self, service, abandon_after, on_worker_start=None):
        """``on_worker_start``: run first in each call worker thread (the mpc's real-time priority)."""
        self.service = service
        self._lock = threading.Lock()      # the proxy is swapped by the caller and by the worker
        self._proxy = None
        self.calls = BoundedCall(self._call, abandon_after, on_abandon=self.drop, on_worker_start=on_worker_start)

    def solve(self, req_msg, timeout, tag=None):
        """bounded_call.Outcome of one SolveMpc call; ``value`` is the SolveMpcResponse when 'ok';
        ``tag`` comes back with the answer if it is late (:meth:`collect`)."""
        return self.calls.call(req_msg, timeout, tag)

    def collect(self):
        """bounded_call.Late of the late call once it has ended (None: none, or still running)."""
        return self.calls.collect()

    def _call(self, req_msg):
        with self._lock:
            if self._proxy is None:
                self._proxy = rospy.ServiceProxy(self.service, SOLVE_MPC, persistent=True)
            proxy = self._proxy
        try:
            return proxy(req_msg)
        except Exception:
            self.drop(proxy)
            raise

    def drop(self, proxy=None):
        """Close the connection (``proxy``: only if it still is that one, so a late failure of an
        abandoned call cannot close its successor's)."""
        with self._lock:
            if self._proxy is None or (proxy is not None and proxy is not self._proxy):
                return
            p, self._proxy = self._proxy, None
        try:
            p.close()                      # shuts the socket down: a read blocked on it returns
        except Exception:  # noqa: BLE001 - closing a broken connection
            pass

    def wait(self, timeout, period):
        """Block until the master knows the service (True) or ``timeout`` [s] passed (False),
        looking every ``period`` [s]: a respawned mpc starts calling within one period of the
        optimizer's registration (rospy.wait_for_service sleeps 0.3 s between its tries)."""
        master = rospy.get_master()
        end = time.monotonic() + timeout
        while not rospy.is_shutdown():
            try:
                if master.lookupService(self.service)[0] == 1:
                    return True
            except Exception:  # noqa: BLE001 - the master is not reachable (yet)
                pass
            if time.monotonic() >= end:
                return False
            time.sleep(period)
        return False

    def close(self):
        self.calls.close()
        self.drop()
