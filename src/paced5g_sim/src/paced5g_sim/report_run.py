"""One recorded mission run: its bags, metadata and metrics (the report's model).

A run directory holds (every file optional except at least one bag):

- ``edge.bag``, ``onboard.bag``: topics of docs/interfaces.md ("What the mission records").
  Other ``*.bag`` files are read too, their role (edge/onboard) taken from the name or topics.
- ``link.json``: the link emulator's counters. Read: ``profile`` and, per direction ("down",
  "up"), ``delay_mean`` [s] (or ``delay_mean_ms``), found at any depth, as a dict keyed by
  direction or as entries carrying a ``direction`` field; an optional top-level
  ``closed_loop_mean`` [s] overrides down + up.
- ``run.yaml``: written by the mission runner. Schema (every field optional):

  ============== ======================================= =====================================
  field          meaning                                 inferred when absent from
  ============== ======================================= =====================================
  name           label in the report                     the directory name
  scenario       1 (tracking) or 2 (obstacle thrown)     2 if the ball was ever active, else 1
  compensation   true/false: estimator on                PredictedState.tau / predictor / mode
  predictor      "paper", "rollout", "none"              PredictedState.predictor
  link_profile   link emulator profile name              link.json ``profile``
  solver         optimizer name                          MpcDiagnostics.solver
  r_s, r_d       safety / obstacle radius [m]            paced5g_control/config/*.yaml, if found
  eval_start     evaluation window start [s, absolute]   end of the reference's hold + settle
  eval_end       evaluation window end [s, absolute]     end of the reference / ground truth
  settle         margin after the hold [s]               2.0
  hold           take-off hold [s] (only used when the   the reference's first movement
                 reference never moves, e.g. hover)
  link           the link counters (as link.json)        link.json
  ============== ======================================= =====================================

  Keys may also sit under a nested ``spec:`` mapping (the mission runner writes its run
  specification there); top-level keys win, and null counts as absent.

"Actual" position: ``sim/ground_truth`` when recorded, else the onboard ``uav/odometry``,
else the edge one (a real flight); the report says which.

The functions at the bottom (``tracking_rms``, ``estimation_rms``, ``obstacle_min_distance``,
``recovery_time``, ``delay_summary``, ``command_rate``, ``solver_summary``) take a run
directory or a loaded :class:`Run` and are what integration tests call on recorded bags.
"""
from __future__ import annotations

import collections
import glob
import json
import os

import numpy as np
import yaml

from paced5g_sim import report_metrics as M

DEFAULT_SETTLE = 2.0  # [s] after the take-off hold before errors count
RECOVERY_TOL = 0.10  # [m] "back within 10 cm of the reference"
MODE_NAMES = {0: "optimal", 1: "shifted", 2: "hover", 3: "uncompensated"}
MODE_UNCOMPENSATED = 3
_CONTROL_CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "paced5g_control", "config")


def load_yaml(path, warnings):
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
        if not isinstance(data, dict):
            raise ValueError("top level is not a mapping")
        return data
    except Exception as exc:
        warnings.append("cannot read %s: %s" % (path, exc))
        return {}


def load_json(path, warnings):
    try:
        with open(path) as f:
            return json.load(f)
    except Exception as exc:
        warnings.append("cannot read %s: %s" % (path, exc))
        return None


def flatten_meta(meta):
    """run.yaml as one flat dict: keys under a nested ``spec`` mapping (the mission runner's
    layout) fill in what the top level leaves out or sets to null."""
    flat = {k: v for k, v in (meta or {}).items() if v is not None}
    spec = flat.get("spec")
    if isinstance(spec, dict):
        for k, v in spec.items():
            if v is not None:
                flat.setdefault(k, v)
    return flat


def link_delays(link):
    """{"profile", "down", "up", "closed_loop"} mean delays [s] from a link.json document."""
    out = {"profile": None, "down": None, "up": None, "closed_loop": None}
    if not isinstance(link, dict):
        return out
    out["profile"] = link.get("profile")

    def mean_of(d):
        if "delay_mean" in d:
            return float(d["delay_mean"])
        if "delay_mean_ms" in d:
            return 1e-3 * float(d["delay_mean_ms"])
        return None

    def walk(node, key=None):
        if isinstance(node, dict):
            direction = node.get("direction", key)
            m = mean_of(node)
            if direction in ("down", "up") and m is not None and out[direction] is None:
                out[direction] = m
                if out["profile"] is None:
                    out["profile"] = node.get("profile")
            for k, v in node.items():
                walk(v, k)
        elif isinstance(node, list):
            for v in node:
                walk(v, key)

    walk(link)
    if "closed_loop_mean" in link:
        out["closed_loop"] = float(link["closed_loop_mean"])
    elif out["down"] is not None and out["up"] is not None:
        out["closed_loop"] = out["down"] + out["up"]
    return out


def _control_radii():
    """(r_s, r_d) from the control package's config, if this checkout has it."""
    for path in sorted(glob.glob(os.path.join(_CONTROL_CONFIG, "*.yaml"))):
        try:
            with open(path) as f:
                data = yaml.safe_load(f) or {}
        except Exception:
            continue
        for node in data.values() if isinstance(data, dict) else ():
            if isinstance(node, dict) and "r_s" in node and "r_d" in node:
                return float(node["r_s"]), float(node["r_d"])
    return None, None


def most_common(values):
    vals = [v for v in values if v]
    return collections.Counter(vals).most_common(1)[0][0] if vals else None


class Run:
    """A run's bags (read once, lazily), metadata and derived quantities."""

    def __init__(self, bags, name=None, meta=None, link=None, source=None, warnings=None):
        self.bags = list(bags)  # [(role or None, path)]
        self.meta = flatten_meta(meta)
        self.link = link if link is not None else self.meta.get("link")
        self.source = source
        self.name = str(self.meta.get("name") or name or (os.path.basename(os.path.normpath(source)) if source else "run"))
        self.warnings = list(warnings or [])
        self._series = None
        self._cache = {}

    # ---- data ------------------------------------------------------------------------------
    def _load(self):
        if self._series is not None:
            return
        from paced5g_sim.report_bags import read_bag

        self._series = {"edge": {}, "onboard": {}}
        self.bag_info = []
        for role, path in self.bags:
            series, info, warns = read_bag(path)
            self.warnings.extend(warns)
            role = role or info.get("role") or "any"
            info["role"] = role
            info["path"] = path
            self.bag_info.append(info)
            for target in (("edge", "onboard") if role == "any" else (role,)):
                for name, s in series.items():
                    self._series[target].setdefault(name, s)

    def get(self, name, role=None):
        """Series of a canonical topic; role None prefers the graph that owns it."""
        self._load()
        if role is not None:
            return self._series.get(role, {}).get(name)
        order = ("onboard", "edge") if name in ("sim/ground_truth", "cmd_vel") else ("edge", "onboard")
        for r in order:
            if name in self._series[r]:
                return self._series[r][name]
        return None

    def actual(self):
        """(t, p, source) of the UAV's actual position, or None."""
        if "actual" not in self._cache:
            gt = self.get("sim/ground_truth")
            if gt is not None:
                res = (gt["t"], gt["p"], "sim/ground_truth")
            else:
                res = None
                for role in ("onboard", "edge"):
                    od = self.get("uav/odometry", role)
                    if od is not None:
                        res = (od["t"], od["p"], "%s uav/odometry (no ground truth recorded)" % role)
                        break
            self._cache["actual"] = res
        return self._cache["actual"]

    def obstacle_track(self):
        """(t, p_uav, p_ball, active, source) of the thrown ball, or None if never active."""
        if "ball" not in self._cache:
            res = None
            gt = self.get("sim/ground_truth")
            if gt is not None and np.any(gt["obstacle_active"] > 0.5):
                res = (gt["t"], gt["p"], gt["obstacle_p"], gt["obstacle_active"] > 0.5, "sim/ground_truth")
            else:
                act = self.actual()
                for role in ("onboard", "edge"):
                    ob = self.get("obstacle/odometry", role)
                    if act is not None and ob is not None and np.any(ob["active"] > 0.5):
                        p_uav = M.interp(ob["t"], act[0], act[1])
                        res = (ob["t"], p_uav, ob["p"], ob["active"] > 0.5, "%s obstacle/odometry" % role)
                        break
            self._cache["ball"] = res
        return self._cache["ball"]

    # ---- metadata --------------------------------------------------------------------------
    def number(self, key):
        """run.yaml's ``key`` as a float; None if absent, or (with a warning) not a finite number."""
        v = self.meta.get(key)
        if v is None:
            return None
        try:
            x = float(v)
        except (TypeError, ValueError):
            x = float("nan")
        if not np.isfinite(x):
            msg = "run.yaml: %s = %r is not a number; ignored" % (key, v)
            if msg not in self.warnings:
                self.warnings.append(msg)
            return None
        return x

    @property
    def compensation(self):
        if "compensation" in self.meta:
            return bool(self.meta["compensation"])
        ps = self.get("uav/predicted_state")
        if ps is not None and len(ps["tau"]):
            if most_common(ps["predictor"]) == "none":
                return False
            return bool(np.nanmax(np.abs(ps["tau"])) > 0.0)
        cmd = self.get("cmd_stamped")
        if cmd is not None and len(cmd["mode"]):
            return not bool(np.any(cmd["mode"] == MODE_UNCOMPENSATED))
        return None

    def _meta_or_bag(self, key, topic, field):
        """run.yaml's ``key``, else the most common value of ``field`` on ``topic``."""
        if self.meta.get(key):
            return str(self.meta[key])
        s = self.get(topic)
        return most_common(s[field]) if s is not None else None

    @property
    def predictor(self):
        return self._meta_or_bag("predictor", "uav/predicted_state", "predictor")

    @property
    def solver(self):
        return self._meta_or_bag("solver", "mpc/diagnostics", "solver")

    @property
    def link_profile(self):
        return self.meta.get("link_profile") or link_delays(self.link)["profile"]

    @property
    def scenario(self):
        s = self.meta.get("scenario")
        if s is not None:
            text = str(s).strip().lower()
            return 2 if (text.endswith("2") or "obstacle" in text) else 1
        return 2 if self.obstacle_track() is not None else 1

    @property
    def kind(self):
        """"obstacle" (scenario 2), "with" / "without" (scenario 1, estimator on / off), "unknown"."""
        if self.scenario == 2:
            return "obstacle"
        c = self.compensation
        return "unknown" if c is None else ("with" if c else "without")

    @property
    def radii(self):
        """(r_s, r_d) [m]; None where unknown."""
        r_s, r_d = self.number("r_s"), self.number("r_d")
        if r_s is None or r_d is None:
            cs, cd = _control_radii()
            r_s = cs if r_s is None else r_s
            r_d = cd if r_d is None else r_d
        return (None if r_s is None else float(r_s)), (None if r_d is None else float(r_d))

    def hold_end(self):
        """Time the reference starts moving (end of the take-off hold), or None. For a
        reference that never moves, its first stamp plus run.yaml's ``hold`` if given."""
        ref = self.get("reference")
        if ref is None or not len(ref["t"]):
            return None
        h = M.hold_end(ref["t"], ref["p"])
        if h is None and self.number("hold") is not None:
            h = float(np.min(ref["t"])) + self.number("hold")
        return h

    def t0(self):
        """Origin of the run's time axes: end of hold, else the first reference / actual sample."""
        h = self.hold_end()
        if h is not None:
            return h
        for s in (self.get("reference"), self.get("sim/ground_truth"), self.get("uav/odometry")):
            if s is not None and len(s["t"]):
                return float(np.min(s["t"]))
        return 0.0

    def window(self, settle=None):
        """Evaluation window (t_start, t_end) [s] on the stamps' clock: run.yaml's, else from the
        end of the hold (or take-off, for a reference that never moves) plus ``settle``, to the
        end of the data. Either end may be None when nothing fixes it.
        """
        if settle is None:
            settle = self.number("settle")
        settle = DEFAULT_SETTLE if settle is None else float(settle)
        start, end = self.number("eval_start"), self.number("eval_end")
        ref, act = self.get("reference"), self.actual()
        if start is None:
            h = self.hold_end()
            if h is None and ref is not None and act is not None:
                err = M.tracking_error(act[0], act[1], ref["t"], ref["p"])
                h = M.first_within(err[0], np.linalg.norm(err[1], axis=1), RECOVERY_TOL)
            if h is None and ref is not None and len(ref["t"]):
                h = float(np.min(ref["t"]))
            start = None if h is None else h + settle
        if end is None:
            ends = [float(np.max(s)) for s in ((ref["t"] if ref is not None else None),
                                                (act[0] if act is not None else None)) if s is not None and len(s)]
            end = min(ends) if ends else None
        return (None if start is None else float(start), None if end is None else float(end))


def load_run(path, name=None):
    """A :class:`Run` from a run directory or a single bag file."""
    warnings = []
    if os.path.isdir(path):
        bags = []
        for fname in sorted(glob.glob(os.path.join(path, "*.bag"))):
            base = os.path.basename(fname)
            role = "edge" if base == "edge.bag" else "onboard" if base == "onboard.bag" else None
            bags.append((role, fname))
        for fname in sorted(glob.glob(os.path.join(path, "*.bag.active"))):
            warnings.append("%s: the recording was not closed (run `rosbag reindex` on it, then rename it to .bag)" % fname)
        if not bags:
            warnings.append("no *.bag in %s" % path)
        meta_path, link_path = os.path.join(path, "run.yaml"), os.path.join(path, "link.json")
        meta = load_yaml(meta_path, warnings) if os.path.exists(meta_path) else {}
        link = load_json(link_path, warnings) if os.path.exists(link_path) else None
        return Run(bags, name=name, meta=meta, link=link, source=path, warnings=warnings)
    if os.path.isfile(path):
        return Run([(None, path)], name=name or os.path.splitext(os.path.basename(path))[0], source=path)
    raise FileNotFoundError("no run directory or bag at %s" % path)


def _as_run(run):
    return run if isinstance(run, Run) else load_run(run)


def _window(run, window):
    return run.window() if window is None else tuple(window)


# ---- metrics on a run (what the report and the integration tests use) ------------------------
def tracking_series(run, window=None):
    """(t, e) actual minus reference [m] inside ``window`` (default: the run's), or None."""
    run = _as_run(run)
    ref, act = run.get("reference"), run.actual()
    if ref is None or act is None:
        return None
    return M.tracking_error(act[0], act[1], ref["t"], ref["p"], _window(run, window) if window is not False else None)


def tracking_rms(run, window=None):
    """RMS tracking error {"x","y","z","euc","mean_euc","max_euc","n"} [m], "actual" source and
    the window used; None without reference or actual position.
    """
    run = _as_run(run)
    w = _window(run, window)
    ts = tracking_series(run, w)
    if ts is None:
        return None
    res = M.rms_xyz(ts[1])
    if res is not None:
        res.update(window=w, actual=run.actual()[2])
    return res


def estimation_series(run, window=None, which="uav"):
    """(t_target, e) predicted minus true at measurement_stamp + tau [m], or None."""
    run = _as_run(run)
    ps = run.get("%s/predicted_state" % which)
    if ps is None:
        return None
    w = _window(run, window) if window is not False else None
    if which == "uav":
        act = run.actual()
        if act is None:
            return None
        t_true, p_true, active = act[0], act[1], ps["active"] > 0.5
    else:
        track = run.obstacle_track()
        if track is None:
            return None
        t_true, p_true = track[0][track[3]], track[2][track[3]]
        active = ps["active"] > 0.5
    return M.estimation_error(ps["t_meas"], ps["tau"], ps["p"], t_true, p_true, active, w)


def estimation_rms(run, window=None, which="uav"):
    """RMS estimation error (as :func:`tracking_rms`) of the UAV's or the obstacle's prediction."""
    run = _as_run(run)
    w = _window(run, window)
    es = estimation_series(run, w, which)
    if es is None:
        return None
    res = M.rms_xyz(es[1])
    if res is not None:
        res.update(window=w, actual=run.actual()[2] if which == "uav" else run.obstacle_track()[4])
    return res


def obstacle_distance_series(run):
    """(t, d) UAV-ball centre distance [m] while the ball is active, or None."""
    track = _as_run(run).obstacle_track()
    if track is None:
        return None
    t, p_uav, p_ball, active, _ = track
    d = np.linalg.norm(np.asarray(p_uav) - np.asarray(p_ball), axis=1)
    ok = active & np.isfinite(d)
    return t[ok], d[ok]


def throws(run):
    """Per throw: {"launch", "end", "min_distance" [m], "t_min"} (times absolute [s])."""
    run = _as_run(run)
    track = run.obstacle_track()
    if track is None:
        return []
    t, _, _, active, _ = track
    dist = obstacle_distance_series(run)
    out = []
    for a, b in M.intervals(t, active):
        d, tm = M.closest_approach(dist[0], dist[1], (a, b))
        out.append({"launch": a, "end": b, "min_distance": d, "t_min": tm})
    return out


def obstacle_min_distance(run):
    """Smallest UAV-ball distance [m] over all throws (None if no throw), and the per-throw list."""
    per = throws(run)
    ds = [x["min_distance"] for x in per if x["min_distance"] is not None]
    return (min(ds) if ds else None), per


def recovery_time(run, tol=RECOVERY_TOL, since="closest", horizon=5.0):
    """Per throw, seconds until the UAV is back within ``tol`` [m] of the reference for good,
    counted from the ball's closest approach (``since="closest"``) or its launch
    (``since="launch"``); None where it did not recover within ``horizon`` or before the next throw.
    """
    run = _as_run(run)
    per = throws(run)
    ts = tracking_series(run, window=False)
    if ts is None or not per:
        return []
    norm = np.linalg.norm(ts[1], axis=1)
    out = []
    for i, th in enumerate(per):
        t_from = th["t_min"] if since == "closest" and th["t_min"] is not None else th["launch"]
        t_stop = per[i + 1]["launch"] if i + 1 < len(per) else None
        out.append(M.recovery_after(ts[0], norm, t_from, tol, horizon, t_stop))
    return out


def delay_summary(run, window=None):
    """Measured closed-loop delay (/delay) against the link emulator's true mean."""
    run = _as_run(run)
    d = run.get("delay")
    link = link_delays(run.link)
    out = {"link": link}
    if d is None or not len(d["t"]):
        return out
    w = _window(run, window)
    sel = M.in_window(d["t"], w)
    if not sel.any():
        sel = np.ones(len(d["t"]), dtype=bool)
    out["tau_new"] = M.percentiles(d["tau_new"][sel])
    out["tau_hat_final"] = float(d["tau_hat"][-1])
    out["tau_hat_mean"] = float(np.mean(d["tau_hat"][sel]))
    out["samples"], out["rejected"] = int(d["samples"][-1]), int(d["rejected"][-1])
    out["method"] = most_common(d["method"])
    if link["closed_loop"]:
        out["tau_hat_rel_error"] = (out["tau_hat_final"] - link["closed_loop"]) / link["closed_loop"]
        # The loop-back also carries the edge's own share (the paper's d3: the stamp is taken
        # before the solve), measured here without the estimator: the edge recorder's receipt
        # of each command minus its stamp.
        cmd = run.get("cmd_stamped", "edge")
        if cmd is not None and len(cmd["t"]) and "bag_t" in cmd:
            out["edge_share"] = float(np.median(cmd["bag_t"] - cmd["t"]))
            out["closed_loop_truth"] = link["closed_loop"] + out["edge_share"]
            out["tau_hat_rel_error_closed_loop"] = (out["tau_hat_final"] - out["closed_loop_truth"]) / \
                out["closed_loop_truth"]
    return out


def command_rate(run, window=None):
    """Rate of /cmd_stamped on the edge (header stamps) and arrivals onboard (record times),
    and the share of commands that never arrived onboard or never came back as cmd_old.
    """
    run = _as_run(run)
    w = _window(run, window)
    out = {}
    edge = run.get("cmd_stamped", "edge")
    onboard = run.get("cmd_stamped", "onboard")
    if edge is not None:
        out["edge"] = M.rate(edge["t"], w)
    if onboard is not None:
        out["onboard"] = M.rate(onboard["bag_t"], w)
    old = run.get("cmd_old")
    if edge is not None:
        sent = set(edge["seq"][M.in_window(edge["t"], w)].astype(np.int64).tolist())
        if sent:
            for key, s in (("lost_down", onboard), ("lost_loopback", old)):
                if s is not None:
                    got = set(s["seq"].astype(np.int64).tolist())
                    out[key] = 1.0 - len(sent & got) / len(sent)
    return out


def solver_summary(run, window=None):
    """Solve time [s] percentiles, deadline misses, success share and modes from /mpc/diagnostics."""
    run = _as_run(run)
    d = run.get("mpc/diagnostics")
    if d is None or not len(d["t"]):
        return None
    sel = M.in_window(d["t"], _window(run, window))
    if not sel.any():
        sel = np.ones(len(d["t"]), dtype=bool)
    modes = collections.Counter(MODE_NAMES.get(int(m), str(int(m))) for m in d["mode"][sel])
    return {"solve_time": M.percentiles(d["solve_time"][sel], (50, 95, 99)), "steps": int(sel.sum()),
            "deadline_missed": int(np.sum(d["deadline_missed"][sel] > 0.5)),
            "deadline_miss_share": float(np.mean(d["deadline_missed"][sel] > 0.5)),
            "success_share": float(np.mean(d["success"][sel] > 0.5)), "modes": dict(modes),
            "solver": run.solver}


def edge_latency(run, window=None):
    """Odometry arriving at the edge to the command leaving it [s], approximated from the edge
    bag: the recorder's receipt of each /cmd_stamped minus measurement_received of the newest
    uav/predicted_state made before that command's stamp. Includes the recorder's own latency.
    """
    run = _as_run(run)
    cmd, ps = run.get("cmd_stamped", "edge"), run.get("uav/predicted_state")
    if cmd is None or ps is None or not len(ps["t"]):
        return None
    order = np.argsort(ps["t"])
    t_ps, recv = ps["t"][order], ps["t_recv"][order]
    sel = M.in_window(cmd["t"], _window(run, window))
    idx = np.searchsorted(t_ps, cmd["t"][sel], side="right") - 1
    ok = idx >= 0
    lat = cmd["bag_t"][sel][ok] - recv[idx[ok]]
    return M.percentiles(lat, (50, 99))
