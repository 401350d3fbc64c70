"""One recorded mission run: its directory, bags and metadata, and what is guessed when missing.

A run directory holds (every file optional except at least one bag):

- ``edge.bag``, ``onboard.bag``: topics of :mod:`paced5g_sim.topics` (docs/interfaces.md, "What
  the mission records"). Other ``*.bag`` files are read too, their role (edge/onboard) taken
  from the name or topics.
- ``link.json``: the link emulator's counters (:mod:`paced5g_sim.report.link`).
- ``trace/*.csv``: the edge nodes' timing marks (paced5g_msgs.trace), joined by
  paced5g_control.latency into the exact odometry-to-command latency.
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
  r_s, r_d       safety / obstacle radius [m]            paced5g_control.config_files.shipped().nmpc,
                                                         if that package is installed
  eval_start     evaluation window start [s, absolute]   end of the reference's hold + settle
  eval_end       evaluation window end [s, absolute]     end of the reference / ground truth
  settle         margin after the hold [s]               2.0
  hold           take-off hold [s] (only used when the   the reference's first movement
                 reference never moves, e.g. hover)
  link           the link counters (as link.json)        link.json
  resources      per process CPU % and peak RSS          (not computed: no edge CPU)
  odometry_twist the odometry twist's layout:            ``world`` in a mission runner's run.yaml
                 ``child_frame_id`` (nav_msgs, issue     (from before #14: it has
                 #14) or ``world`` (the velocity)        ``edge_master``), else ``child_frame_id``
  ============== ======================================= =====================================

  Keys may also sit under a nested ``spec:`` mapping (the mission runner writes its run
  specification there); top-level keys win, and null counts as absent.

"Actual" position: ``sim/ground_truth`` when recorded, else the onboard ``uav/odometry``,
else the edge one (a real flight); the report says which.
"""
from __future__ import annotations

import collections
import glob
import json
import os

import numpy as np
import yaml

from paced5g_msgs.modes import MODE_UNCOMPENSATED
from paced5g_sim.report import timeseries as T
from paced5g_sim.report.bags import read_bag
from paced5g_sim.report.link import link_delays
from paced5g_sim.topics import ONBOARD_ONLY, TWIST_BODY, TWIST_LAYOUTS, TWIST_WORLD

DEFAULT_SETTLE = 2.0  # [s] after the take-off hold before errors count
RECOVERY_TOL = 0.10  # [m] "back within 10 cm of the reference"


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


def shipped_radii():
    """(r_s, r_d) [m] of paced5g_control's shipped NMPC configuration, for runs whose run.yaml
    does not say (a real flight's bags); (None, None) where that package is not installed, as on
    a machine that only has the bags. Imported here, not at the top, for that machine's sake.
    """
    try:
        from paced5g_control import config_files

        nmpc = config_files.shipped().nmpc
    except Exception:  # not installed, or its config missing or broken: the report goes on without
        return None, None
    return float(nmpc.r_s), float(nmpc.r_d)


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
        self._series = {"edge": {}, "onboard": {}}
        self.bag_info = []
        twist = self.odometry_twist
        for role, path in self.bags:
            series, info, warns = read_bag(path, twist)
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
        order = ("onboard", "edge") if name in ONBOARD_ONLY else ("edge", "onboard")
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
                        p_uav = T.interp(ob["t"], act[0], act[1])
                        res = (ob["t"], p_uav, ob["p"], ob["active"] > 0.5, "%s obstacle/odometry" % role)
                        break
            self._cache["ball"] = res
        return self._cache["ball"]

    def ball_tracks(self):
        """{ball id: (t, p (K, 3), active (K,))} of every ball from the ground truth's per-ball
        arrays (issue 17), else {0: the single ball} (older bags), else {}."""
        if "balls" not in self._cache:
            gt = self.get("sim/ground_truth")
            res = {}
            if gt is not None and any(len(a) for a in gt["balls_active"]):
                n = max(len(a) for a in gt["balls_active"])
                act = np.zeros((len(gt["t"]), n), dtype=bool)
                pos = np.full((len(gt["t"]), n, 3), np.nan)
                for k, (a, p) in enumerate(zip(gt["balls_active"], gt["balls_p"])):
                    m = min(len(a), len(p) // 3)
                    act[k, :m] = a[:m]
                    pos[k, :m] = np.reshape(p[:3 * m], (m, 3))
                res = {i: (gt["t"], pos[:, i], act[:, i]) for i in range(n) if act[:, i].any()}
            else:
                track = self.obstacle_track()
                if track is not None:
                    res = {0: (track[0], track[2], track[3])}
            self._cache["balls"] = res
        return self._cache["balls"]

    def trace_dir(self):
        """``<run dir>/trace`` when it holds timing marks (the mission runner's edge nodes write them,
        paced5g_msgs.trace), else None."""
        d = os.path.join(self.source, "trace") if self.source and os.path.isdir(self.source) else None
        return d if d and glob.glob(os.path.join(d, "*.csv")) else None

    # ---- metadata --------------------------------------------------------------------------
    @property
    def odometry_twist(self):
        """The layout of the bags' odometry twist (report.bags): run.yaml's ``odometry_twist``; a
        mission runner's run.yaml without it (it names ``edge_master``) is from before issue #14,
        when the twist held the world velocity; bags without run.yaml (a real flight) follow
        nav_msgs (child_frame_id). An unknown value: None (odometry velocities not read, a warning)."""
        v = self.meta.get("odometry_twist")
        if v is None:
            return TWIST_WORLD if "edge_master" in self.meta else TWIST_BODY
        if v not in TWIST_LAYOUTS:
            msg = "run.yaml: odometry_twist = %r is not one of %s: odometry velocities not read" % (v, TWIST_LAYOUTS)
            if msg not in self.warnings:
                self.warnings.append(msg)
            return None
        return v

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
    def mismatch(self):
        """The simulator preset the run flew (run.yaml; None for a real flight or an old run)."""
        return self.meta.get("mismatch")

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
            cs, cd = shipped_radii()
            r_s = cs if r_s is None else r_s
            r_d = cd if r_d is None else r_d
        return (None if r_s is None else float(r_s)), (None if r_d is None else float(r_d))

    def hold_end(self):
        """Time the reference starts moving (end of the take-off hold), or None. For a
        reference that never moves, its first stamp plus run.yaml's ``hold`` if given."""
        ref = self.get("reference")
        if ref is None or not len(ref["t"]):
            return None
        h = T.hold_end(ref["t"], ref["p"])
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
                err = T.tracking_error(act[0], act[1], ref["t"], ref["p"])
                h = T.first_within(err[0], np.linalg.norm(err[1], axis=1), RECOVERY_TOL)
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
