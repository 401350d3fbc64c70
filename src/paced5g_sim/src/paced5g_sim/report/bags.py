"""Read a mission's rosbags into numpy time series (for the report; no master needed).

rosbag deserialises with the message definitions stored in the bag, so this works on bags
copied to a machine without paced5g_msgs built. Topics are found by name (docs/interfaces.md,
"What the mission records") or, when a launch file pushed them into a namespace, by a unique
name suffix with the expected message type. A missing topic is simply absent from the result;
a bag that cannot be read is reported in ``warnings``, never raised.

Every series is a dict of arrays; ``t`` is the message's header stamp [s] (the publisher's
clock), ``bag_t`` the time the recorder received it (the recording graph's clock).

Only scalar fields of MpcDiagnostics are read, so bags of both its layouts decode: the old one
(``counter_names``/``counter_values``, ``geometry_msgs/Point[] predicted_positions``) and the
new one (counters on ``/diagnostics``, a flat ``float64[] predicted_positions``). The 1 Hz
``/diagnostics`` counters are kept per status name as {key: value} strings.

Odometry velocity ``v`` is always world-frame here. Since issue #14 the producers put the twist in
``child_frame_id`` (the body frame of the pose's orientation, nav_msgs' definition): ``read_bag``
rotates it back with the recorded orientation (kept as ``q``, x y z w). A bag recorded before
then held the world velocity itself: the caller says which (``twist``, paced5g_sim.topics
``TWIST_BODY`` / ``TWIST_WORLD``; the report takes it from run.yaml, report.run); ``twist=None``
(a layout not known) leaves ``v`` NaN rather than guess.
"""
from __future__ import annotations

import collections
import math
import os

import numpy as np

from paced5g_msgs.rotations import rotate_to_world
from paced5g_sim.topics import EDGE_ONLY, ONBOARD_ONLY, TWIST_BODY, TWIST_LAYOUTS, TWIST_WORLD, TYPES


def _t(stamp):
    return stamp.secs + 1e-9 * stamp.nsecs


def _xyz(v):
    return (v.x, v.y, v.z)


def _odometry(msg):
    cov0 = msg.pose.covariance[0] if len(msg.pose.covariance) else 0.0
    o = msg.pose.pose.orientation
    return {"t": _t(msg.header.stamp), "p": _xyz(msg.pose.pose.position), "v": _xyz(msg.twist.twist.linear),
            "q": (o.x, o.y, o.z, o.w), "active": cov0 >= 0.0}


def world_velocity(v, q, twist):
    """(n, 3) world-frame velocities of odometry twists ``v`` (n, 3) recorded with orientations ``q``
    (n, 4: x y z w) in layout ``twist``: TWIST_BODY rotates them, TWIST_WORLD keeps them, None gives
    NaN. A quaternion that is not one (norm off by more than 1 %) gives NaN for its row."""
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    if twist == TWIST_WORLD:
        return v
    out = np.full_like(v, np.nan)
    if twist != TWIST_BODY:
        return out
    for i, (vi, qi) in enumerate(zip(v, np.asarray(q, dtype=float).reshape(-1, 4))):
        n = float(np.linalg.norm(qi))
        if abs(n - 1.0) <= 0.01:
            out[i] = rotate_to_world(*(qi / n), vi)
    return out


def _ground_truth(msg):
    return {"t": _t(msg.header.stamp), "p": _xyz(msg.position), "v": _xyz(msg.velocity),
            "rpy": (msg.roll, msg.pitch, msg.yaw), "locked": bool(msg.motors_locked),
            "obstacle_active": bool(msg.obstacle_active), "obstacle_p": _xyz(msg.obstacle_position),
            "obstacle_v": _xyz(msg.obstacle_velocity),
            # every ball (issue 17; absent from older bags: only the single fields above)
            "balls_active": tuple(bool(a) for a in getattr(msg, "obstacles_active", ())),
            "balls_p": tuple(getattr(msg, "obstacles_position", ()))}


def _predicted_obstacles(msg):
    """obstacles/predicted_state: one row per message, its tracks as tuples (OBSTACLE_FIELDS)."""
    return {"t": _t(msg.header.stamp), "obstacles": [
        (o.id, _t(o.state.measurement_stamp), o.state.tau) + _xyz(o.state.position)
        + (bool(o.state.active), o.samples, o.position_sigma, o.track) for o in msg.obstacles]}


OBSTACLE_FIELDS = ("id", "t_meas", "tau", "x", "y", "z", "active", "samples", "position_sigma", "track")


def _reference(msg):
    if not msg.points:
        return None
    p0 = msg.points[0]
    return {"t": _t(msg.header.stamp), "p": _xyz(p0.position), "v": _xyz(p0.velocity), "dt": msg.dt,
            "shape": msg.shape}


def _predicted(msg):
    return {"t": _t(msg.header.stamp), "t_meas": _t(msg.measurement_stamp), "t_recv": _t(msg.measurement_received),
            "tau": msg.tau, "p": _xyz(msg.position), "v": _xyz(msg.velocity), "active": bool(msg.active),
            "predictor": msg.predictor, "last_cmd_seq": msg.last_cmd_seq,
            # the observer's bias (absent from bags recorded before it existed: NaN, "")
            "d": _xyz(msg.disturbance) if hasattr(msg, "disturbance") else [math.nan] * 3,
            "disturbance_state": getattr(msg, "disturbance_state", "")}


def _delay(msg):
    return {"t": _t(msg.header.stamp), "tau_new": msg.tau_new, "tau_hat": msg.tau_hat, "samples": msg.samples,
            "rejected": msg.rejected, "method": msg.method,
            # the change detector and the onboard clock offset (absent from older bags: 0, NaN, False)
            "changes": getattr(msg, "changes", 0),
            "clock_offset": getattr(msg, "clock_offset", math.nan),
            "clock_offset_error": getattr(msg, "clock_offset_error", math.nan),
            "clock_synced": bool(getattr(msg, "clock_synced", False))}


def _command(msg):
    return {"t": _t(msg.header.stamp), "seq": msg.seq, "thrust": msg.thrust, "roll": msg.roll, "pitch": msg.pitch,
            "mode": msg.mode}


def _mpc_diagnostics(msg):
    return {"t": _t(msg.header.stamp), "seq": msg.seq, "solver": msg.solver, "status": msg.status,
            "success": bool(msg.success), "mode": msg.mode, "iterations": msg.iterations,
            "solve_time": msg.solve_time, "obstacle_violation": msg.obstacle_violation,
            "min_obstacle_distance": msg.min_obstacle_distance, "tau": msg.tau,
            "deadline_missed": bool(msg.deadline_missed),
            # the command's health and its plan's age (absent from bags recorded before them: NaN)
            "health": float(getattr(msg, "health", math.nan)), "plan_age": float(getattr(msg, "plan_age", math.nan))}


def _diagnostic_array(msg):
    return {"t": _t(msg.header.stamp), "status": {s.name: {kv.key: kv.value for kv in s.values} for s in msg.status}}


def _twist(msg):
    return {"thrust": msg.linear.z, "roll_deg": msg.linear.y, "pitch_deg": msg.linear.x}


def _string(msg):
    """arbiter/mode (std_msgs/String, no header): its time is the recorder's, ``bag_t``."""
    return {"data": msg.data}


def _tunnel_stats(msg):
    drops = dict(zip(msg.drop_reasons, (int(c) for c in msg.drop_counts)))
    for ts in msg.topics:
        for reason, count in zip(ts.drop_reasons, ts.drop_counts):
            key = "%s:%s" % (ts.topic, reason)
            drops[key] = drops.get(key, 0) + int(count)
    return {"t": _t(msg.header.stamp), "endpoint": msg.endpoint, "drops": drops,
            "messages": {"%s:%s" % (ts.topic, ts.direction): int(ts.messages) for ts in msg.topics}}


CONVERTERS = {
    "nav_msgs/Odometry": _odometry,
    "paced5g_msgs/SimGroundTruth": _ground_truth,
    "paced5g_msgs/ReferenceHorizon": _reference,
    "paced5g_msgs/PredictedState": _predicted,
    "paced5g_msgs/PredictedObstacles": _predicted_obstacles,
    "paced5g_msgs/DelayEstimate": _delay,
    "paced5g_msgs/ControlStamped": _command,
    "paced5g_msgs/MpcDiagnostics": _mpc_diagnostics,
    "geometry_msgs/Twist": _twist,
    "std_msgs/String": _string,
    "paced5g_msgs/TunnelStats": _tunnel_stats,
    "diagnostic_msgs/DiagnosticArray": _diagnostic_array,
}
# fields kept as Python lists (strings, dicts) instead of numpy arrays
_OBJECT_FIELDS = ("shape", "predictor", "method", "solver", "status", "endpoint", "drops", "messages", "data",
                  "disturbance_state", "balls_active", "balls_p", "obstacles")


def resolve_topics(available):
    """Map canonical topic names to the bag's topics. ``available``: {topic: msg_type}.

    Exact name (with or without the leading slash) first, else the one topic ending in
    ``/<name>`` with an accepted type; ambiguous suffix matches are left out.
    """
    found = {}
    for name, types in TYPES.items():
        for cand in ("/" + name, name):
            if available.get(cand) in types:
                found[name] = cand
                break
        else:
            hits = [tp for tp, ty in available.items() if tp.endswith("/" + name) and ty in types]
            if len(hits) == 1:
                found[name] = hits[0]
    return found


def infer_role(path, available):
    """"edge", "onboard" or "any" (use for both) from the file name, else from the topics."""
    base = os.path.basename(path).lower()
    if "edge" in base and "onboard" not in base:
        return "edge"
    if "onboard" in base:
        return "onboard"
    names = set(resolve_topics(available))
    edge = bool(names & set(EDGE_ONLY))
    onboard = bool(names & set(ONBOARD_ONLY))
    if edge != onboard:
        return "edge" if edge else "onboard"
    return "any"


def _columns(rows):
    out = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        out[key] = vals if key in _OBJECT_FIELDS else np.asarray(vals, dtype=float)
    return out


def read_bag(path, twist=TWIST_BODY):
    """Read one bag. Returns (series, info, warnings): series {canonical topic: {field: array}},
    info {"topics": {bag topic: type}, "role": ..., "start": s, "end": s}. ``twist``: the layout of
    the odometry twist (module docstring); its velocities come out world-frame.
    """
    if twist is not None and twist not in TWIST_LAYOUTS:
        raise ValueError("odometry twist layout must be one of %s or None, got %r" % (TWIST_LAYOUTS, twist))
    import rosbag

    warnings = []
    try:
        bag = rosbag.Bag(path, "r")
    except Exception as exc:  # unindexed, truncated, not a bag: report and carry on
        return {}, {"topics": {}, "role": None}, ["cannot read %s: %s" % (path, exc)]
    with bag:
        tinfo = bag.get_type_and_topic_info().topics
        available = {tp: ti.msg_type for tp, ti in tinfo.items()}
        mapping = resolve_topics(available)
        info = {"topics": available, "role": infer_role(path, available), "mapping": mapping}
        try:
            info["start"], info["end"] = bag.get_start_time(), bag.get_end_time()
        except Exception:  # an empty bag has no start time
            info["start"] = info["end"] = None
        by_topic = {bag_topic: name for name, bag_topic in mapping.items()}
        rows = collections.defaultdict(list)
        bad = collections.Counter()
        try:
            for topic, msg, t in bag.read_messages(topics=list(by_topic)):
                name = by_topic[topic]
                try:
                    row = CONVERTERS[available[topic]](msg)
                except (AttributeError, IndexError, TypeError):  # a different version of the message
                    bad[name] += 1
                    continue
                if row is not None:
                    row["bag_t"] = _t(t)
                    rows[name].append(row)
        except Exception as exc:  # a truncated chunk: keep what was read
            warnings.append("%s: stopped reading after an error: %s" % (path, exc))
    for name, n in bad.items():
        warnings.append("%s: %d messages on %s could not be converted (different message version?)" % (path, n, name))
    series = {name: _columns(r) for name, r in rows.items()}
    for name, cols in series.items():
        if "nav_msgs/Odometry" in TYPES.get(name, ()) and "q" in cols:
            cols["v"] = world_velocity(cols["v"], cols["q"], twist)
    return series, info, warnings
