"""How a fault flight went, from its bags: deviation, floor contact, failsafe, recovery (ROS-free).

The error is the simulator's ground truth (``sim/ground_truth``, true time) minus the reference
in effect: the point due at that time of the newest genuine reference horizon the edge had
published (``/reference`` from ``/trajectory_generator`` only, so injected references do not
count; a horizon is used up to its last point, later the reference is unknown). The edge's
recorders are ``edge.bag`` and, after an edge master restart, ``edge_restart<n>.bag`` (the first
recorder loses the graph with its master); the reference is known wherever one of them has it.
``arbiter/mode`` (onboard.bag) says whether the onboard failsafe engaged ("?" when it is not
recorded: an onboard tunnel that does not publish it).

:func:`evaluate` works on arrays (unit-tested without bags); :func:`load` reads a run directory
(rosbag's Python API, imported there); :func:`targets` says which of the issue's targets a row
meets, with the bounds of :class:`Bounds`.
"""
import glob
import math
import os
from dataclasses import dataclass

import numpy as np

GENUINE_REFERENCE = "/trajectory_generator"
EVAL_STEP = 0.02     # [s] ground truth is evaluated at 50 Hz
JUMP = 0.2           # [m] the reference in effect moving this far in one EVAL_STEP is a jump (10 m/s)


@dataclass
class Bounds:
    """The issue's targets [m, s]; the rostests set them from their .test parameters."""

    max_deviation: float = 0.5     # no deviation above this after take-off
    floor_z: float = 0.02          # ground truth below this (or motors locked) after take-off: floor contact
    landing_radius: float = 0.3    # a failsafe landing within this of its hold point (horizontal)
    recover_tol: float = 0.10      # "recovered": the error stays below this ...
    recover_within: float = 5.0    # ... from this long after a kill
    max_rms_during: float = 0.05   # RMS during a delay step
    max_delay_follow: float = 0.5  # tau_hat follows a delay step within this, both ways
    settle: float = 1.0            # the error must stay below recover_tol for this long before the end


@dataclass
class FlightData:
    """A fault flight's series: ground truth, genuine references, arbiter modes, onboard commands."""

    t: np.ndarray                  # ground truth times [s]
    p: np.ndarray                  # (n, 3) [m]
    v: np.ndarray                  # (n, 3) [m/s]
    locked: np.ndarray             # motors locked
    refs: list                     # [(receipt time, stamp, dt, points (m, 3))] in receipt order
    modes: list = None             # [(time, "edge" | "failsafe:hold" | ...)]; None: not recorded
    cmd_onboard: np.ndarray = None  # receipt times of the onboard graph's cmd_stamped [s]
    thrust: np.ndarray = None      # their thrust [N]
    delay: np.ndarray = None       # /delay rows (edge arrival time [s], tau_new [s], tau_hat [s])
    thrust_limits: tuple = None    # the NMPC's (thrust_min, thrust_max) [N]


def delay_follow(delay, t_on, t_off):
    """How long tau_hat takes to follow a step of the closed-loop delay applied on [t_on, t_off]
    (edge times), up and back down: (up, down) [s] or None where it never does.

    The levels are the median tau_new of the second before the step and of the step's second
    half; a way is timed from the first loop-back that shows the new level (tau_new past the
    midpoint: nothing can be learnt before it arrives) until tau_hat is within a quarter of the
    step of the new level for good."""
    if delay is None or not len(delay):
        return None, None
    t, new, hat = delay[:, 0], delay[:, 1], delay[:, 2]
    before = new[(t >= t_on - 1.0) & (t < t_on)]
    during = new[(t >= 0.5 * (t_on + t_off)) & (t <= t_off)]
    if not len(before) or not len(during):
        return None, None
    lo, hi = float(np.median(before)), float(np.median(during))
    mid, tol = 0.5 * (lo + hi), 0.25 * abs(hi - lo)

    def follow(t0, t1, level, past):
        w = (t >= t0) & (t <= t1)
        seen = np.flatnonzero(w & past(new))
        if not len(seen):
            return None
        first = t[seen[0]]
        off = np.flatnonzero(w & (t >= first) & (np.abs(hat - level) > tol))
        last = t[off[-1]] if len(off) else first
        return float(last - first) if last < t1 - 0.2 else None

    up = follow(t_on, t_off, hi, lambda x: (x - mid) * np.sign(hi - lo) > 0)
    down = follow(t_off, t_off + 3.0, lo, lambda x: (x - mid) * np.sign(hi - lo) < 0)
    return up, down


def reference_at(refs, t):
    """(len(t), 3) reference in effect at times ``t`` (NaN where unknown; see the module doc)."""
    t = np.asarray(t, dtype=float)
    out = np.full((len(t), 3), np.nan)
    if not refs:
        return out
    rx = np.array([r[0] for r in refs])
    idx = np.searchsorted(rx, t, side="right") - 1
    for j in np.unique(idx[idx >= 0]):
        _, stamp, dt, pts = refs[j]
        sel = idx == j
        if len(pts) == 0 or not dt > 0:
            continue
        i = np.rint((t[sel] - stamp) / dt).astype(int)
        ok = i <= len(pts) - 1
        i = np.clip(i, 0, len(pts) - 1)
        vals = pts[i]
        vals[~ok] = np.nan
        out[sel] = vals
    return out


def _first(mask):
    w = np.flatnonzero(mask)
    return int(w[0]) if len(w) else None


def _rms(e):
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e ** 2))) if len(e) else None


def evaluate(data, t_start, t_fault, t_end, fault_duration=0.0, bounds=None):
    """The numbers of one fault flight, judged on [t_start (take-off done), t_end] [s]:

    max_deviation [m] (and when), floor_contact (time or None), failsafe (True/False/None) and
    its phases, longest gap between onboard commands after the fault [s], recovery [s after the
    fault, until the error stays below recover_tol to the end; None: never], rms_after [m] (from
    recovery to the end), rms_during [m] (the fault's own duration), rms_before [m], landing
    (distance of a failsafe touchdown from the hold point [m]), reference_unknown [s],
    reference_jumps [(s after the fault, m)] (the reference in effect jumping by more than JUMP:
    a deviation there is the reference's, before the drone could follow).
    """
    b = bounds or Bounds()
    sel = (data.t >= t_start) & (data.t <= t_end)
    t, p, v, locked = data.t[sel], data.p[sel], data.v[sel], data.locked[sel]
    ref = reference_at(data.refs, t)
    err = np.linalg.norm(p - ref, axis=1)
    known = np.isfinite(err)
    step = np.linalg.norm(np.diff(ref, axis=0), axis=1) if len(t) > 1 else np.zeros(0)
    jumps = np.flatnonzero(np.nan_to_num(step, nan=0.0) > JUMP) + 1
    m = {"t_start": t_start, "t_fault": t_fault, "t_end": t_end, "samples": int(len(t)),
         "reference_unknown": float(np.sum(~known) * EVAL_STEP),
         "reference_jumps": [(float(t[i] - t_fault), float(step[i - 1])) for i in jumps]}
    if known.any():
        k = int(np.nanargmax(np.where(known, err, -1.0)))
        m["max_deviation"], m["max_deviation_at"] = float(err[k]), float(t[k] - t_fault)
    else:
        m["max_deviation"] = m["max_deviation_at"] = None
    floor = (p[:, 2] < b.floor_z) | locked
    i = _first(floor)
    m["floor_contact"] = None if i is None else float(t[i] - t_fault)

    # the failsafe: from arbiter/mode, else unknown; the longest silence of commands onboard
    if data.modes is None:
        m["failsafe"], m["failsafe_phases"] = None, []
    else:
        phases = [mode for tm, mode in data.modes if t_start <= tm <= t_end and mode.startswith("failsafe")]
        m["failsafe"] = bool(phases)
        m["failsafe_phases"] = sorted(set(ph.split(":", 1)[-1] for ph in phases))
    m["command_gap"] = None
    if data.cmd_onboard is not None and len(data.cmd_onboard):
        c = np.sort(data.cmd_onboard)
        c = np.concatenate([c[(c >= t_fault) & (c <= t_end)], [t_end]])
        before = data.cmd_onboard[data.cmd_onboard < t_fault]
        if len(before):
            c = np.concatenate([[before.max()], c])
        m["command_gap"] = float(np.max(np.diff(c))) if len(c) > 1 else None

    # recovery: the error below the tolerance from some time after the fault to the end
    after = (t >= t_fault) & known
    bad = after & (err >= b.recover_tol)
    if not after.any():
        m["recovery"] = None
    elif not bad.any():
        m["recovery"] = 0.0
    else:
        last = t[np.flatnonzero(bad)[-1]]
        m["recovery"] = None if t_end - last < b.settle else float(last + EVAL_STEP - t_fault)
    if m["recovery"] is not None:
        m["rms_after"] = _rms(err[after & (t >= t_fault + m["recovery"])])
    else:
        m["rms_after"] = None
    m["rms_before"] = _rms(err[(t < t_fault) & known])
    m["rms_during"] = _rms(err[(t >= t_fault) & (t <= t_fault + fault_duration) & known]) if fault_duration > 0 \
        else None

    # a delay step: the estimate follows it, and the NMPC stays off its thrust limits
    m["delay_follow_up"] = m["delay_follow_down"] = m["thrust_both_limits"] = None
    if fault_duration > 0:
        m["delay_follow_up"], m["delay_follow_down"] = delay_follow(data.delay, t_fault, t_fault + fault_duration)
    if data.thrust is not None and data.thrust_limits is not None and len(data.thrust):
        lo, hi = data.thrust_limits
        w = (data.cmd_onboard >= t_fault) & (data.cmd_onboard <= t_fault + fault_duration + 1.0)
        f = data.thrust[w]
        m["thrust_both_limits"] = bool(len(f) and np.any(f <= lo + 1e-3) and np.any(f >= hi - 1e-3))

    # a failsafe landing: where it touched down against where it held
    m["landing"] = m["touchdown_speed"] = None
    if i is not None:
        hold = None
        if data.modes:
            holds = [tm for tm, mode in data.modes if tm >= t_fault - 1.0 and mode == "failsafe:hold"]
            if holds:
                hold = holds[0]
        if hold is None and data.cmd_onboard is not None and m["command_gap"]:
            c = np.sort(data.cmd_onboard)
            c = c[c < t[i]]
            if len(c):
                hold = float(c[-1]) + 0.25   # the failsafe's timeout after the last command
        if hold is not None:
            j = min(int(np.searchsorted(t, hold)), len(t) - 1)
            m["landing"] = float(np.linalg.norm(p[i, :2] - p[j, :2]))
            m["touchdown_speed"] = float(abs(v[i, 2]))
    return m


JUDGED = ("fly", "kill", "delay")


def targets(judged, m, bounds=None):
    """[(key, target, measured, met)] of a row judged as ``judged``: "fly" (no floor contact, deviation
    bounded), "kill" (the same unless the failsafe landed it, then a landing near its hold point;
    and back on the reference within ``recover_within``), "delay" (as "fly", and the RMS during
    the step bounded)."""
    if judged not in JUDGED:
        raise ValueError("judged must be one of %s, got %r" % (JUDGED, judged))
    b = bounds or Bounds()
    out = []
    landed = m["floor_contact"] is not None and m["landing"] is not None and m["failsafe"] is not False
    if judged == "kill" and landed:
        out.append(("landing", "a failsafe landing within %.0f cm of its hold point" % (100 * b.landing_radius),
                    "%.0f cm" % (100 * m["landing"]), m["landing"] <= b.landing_radius))
    else:
        out.append(("floor", "no floor contact", "none" if m["floor_contact"] is None else
                    "at %+.1f s" % m["floor_contact"], m["floor_contact"] is None))
        dev = m["max_deviation"]
        out.append(("deviation", "deviation <= %.0f cm" % (100 * b.max_deviation), _cm(dev),
                    dev is not None and dev <= b.max_deviation))
    if judged == "kill":
        rec = m["recovery"]
        out.append(("recovery", "back within %.0f cm in %.0f s" % (100 * b.recover_tol, b.recover_within),
                    "never" if rec is None else "%.1f s" % rec, rec is not None and rec <= b.recover_within))
    if judged == "delay":
        rms = m.get("rms_during")
        out.append(("rms_during", "RMS during the step <= %.0f cm" % (100 * b.max_rms_during), _cm(rms),
                    rms is not None and rms <= b.max_rms_during))
        up, down = m.get("delay_follow_up"), m.get("delay_follow_down")
        out.append(("delay_follow", "tau_hat follows the step within %.1f s both ways" % b.max_delay_follow,
                    "up %s, down %s" % tuple("never" if x is None else "%.2f s" % x for x in (up, down)),
                    up is not None and down is not None and max(up, down) <= b.max_delay_follow))
        both = m.get("thrust_both_limits")
        out.append(("thrust", "thrust never at both limits during the step",
                    "?" if both is None else ("at both" if both else "no"), both is False))
    return out


def _cm(x):
    return "-" if x is None or not math.isfinite(x) else "%.1f cm" % (100 * x)


def load(run_dir):
    """:class:`FlightData` of a run directory (onboard.bag, edge.bag, edge_restart*.bag)."""
    import rosbag

    def stamp(s):
        return s.secs + 1e-9 * s.nsecs

    gt, modes, cmd, thrust, delay, has_mode = [], [], [], [], [], False
    with rosbag.Bag(os.path.join(run_dir, "onboard.bag")) as bag:
        has_mode = "/arbiter/mode" in bag.get_type_and_topic_info().topics
        for topic, msg, t in bag.read_messages(topics=["/sim/ground_truth", "/arbiter/mode", "/cmd_stamped"]):
            if topic == "/sim/ground_truth":
                ts = stamp(msg.header.stamp)
                if gt and ts < gt[-1][0] + EVAL_STEP - 1e-4:
                    continue
                gt.append((ts, msg.position.x, msg.position.y, msg.position.z, msg.velocity.x, msg.velocity.y,
                           msg.velocity.z, float(msg.motors_locked)))
            elif topic == "/arbiter/mode":
                modes.append((t.to_sec(), msg.data))
            else:
                cmd.append(t.to_sec())
                thrust.append(msg.thrust)
    refs = []
    for path in sorted(glob.glob(os.path.join(run_dir, "edge*.bag"))):
        with rosbag.Bag(path) as bag:
            for topic, msg, t, hdr in bag.read_messages(topics=["/reference", "/delay"], return_connection_header=True):
                if topic == "/delay":
                    delay.append((stamp(msg.header.stamp), msg.tau_new, msg.tau_hat))
                    continue
                caller = hdr.get("callerid", b"")
                if (caller.decode("utf-8", "replace") if isinstance(caller, bytes) else caller) != GENUINE_REFERENCE:
                    continue
                pts = np.array([(q.position.x, q.position.y, q.position.z) for q in msg.points]).reshape(-1, 3)
                refs.append((t.to_sec(), stamp(msg.header.stamp), msg.dt, pts))
    refs.sort(key=lambda r: r[0])
    g = np.array(gt, dtype=float).reshape(-1, 8)
    return FlightData(t=g[:, 0], p=g[:, 1:4], v=g[:, 4:7], locked=g[:, 7] > 0.5, refs=refs,
                      modes=sorted(modes) if has_mode else None, cmd_onboard=np.array(cmd, dtype=float),
                      thrust=np.array(thrust, dtype=float), delay=np.array(sorted(delay), dtype=float).reshape(-1, 3),
                      thrust_limits=_thrust_limits())


def _thrust_limits():
    from paced5g_control.config_files import shipped

    n = shipped().nmpc
    return n.thrust_min, n.thrust_max
