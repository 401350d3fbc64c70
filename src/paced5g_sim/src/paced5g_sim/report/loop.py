"""The edge's real-time loop on plain data: fallback steps and their causes, the edge's CPU (ROS-free).

A run's loop keeps its margin when every 30 Hz step flies a command solved this step on a fresh
state. A **fallback step** is one that does not: its command's mode is not a solved one
(``optimal``, or ``uncompensated`` with the estimator off: so ``shifted`` or ``hover``) or its
health is not ``OPTIMAL`` (MpcDiagnostics ``mode``/``health``; bags recorded before the health
field count by the mode alone). Its cause is read from MpcDiagnostics ``status``, which names the
counter of the failure (paced5g_control's mpc node): ``optimizer_timeout`` (the answer was later
than ``time_budget``), ``optimizer_busy`` (the previous call was still running), ``state_stale``
(no fresh prediction), ``optimizer_failure`` / ``optimizer_unsolved`` (the optimizer answered,
unusably). Any other status is kept as ``other: <status>``, so a new failure shows up in the
report by its own name instead of being lost.

The edge's CPU comes from the mission runner's per-process measurement (run.yaml ``resources``,
and ``machine``: the whole machine's, to tell how busy it was besides the run):
the edge stack is every process of the edge graph's launch (``edge/*``: the five nodes and their
roslaunch); the edge graph's master (``roscore_edge/*``) is shown apart, since a deployment may
share one master between drones or run none.
"""
from __future__ import annotations

import collections
import re

import numpy as np

from paced5g_msgs.modes import HEALTH_OPTIMAL, SOLVED_MODES

CAUSES = ("timeout", "busy", "stale", "failure")   # the causes, in the report's order
STATUS_CAUSE = {"optimizer_timeout": "timeout", "timeout": "timeout",
                "optimizer_busy": "busy", "busy": "busy",
                "state_stale": "stale", "stale": "stale",
                "optimizer_failure": "failure", "failure": "failure",
                "optimizer_unsolved": "failure", "unsolved": "failure"}
EDGE_PREFIX, MASTER_PREFIX = "edge/", "roscore_edge/"
DEFINITION = ("a 30 Hz step whose command is not solved this step on a fresh state: "
              "MpcDiagnostics mode not optimal/uncompensated (shifted or hover), or health not OPTIMAL")


def fallback_cause(status, answered=False):
    """The cause of one fallback step from its MpcDiagnostics ``status``: one of :data:`CAUSES`, or
    ``other: <status>``. The status's first word decides ("optimizer_unsolved: max_iter" is a
    failure); a status unknown here on a step the optimizer ``answered`` (MpcDiagnostics.solver set:
    the solver's own status string) is a failure too."""
    text = str(status or "").strip()
    word = re.split(r"[\s:(]", text, maxsplit=1)[0] if text else ""
    if word in STATUS_CAUSE:
        return STATUS_CAUSE[word]
    if answered:
        return "failure"
    return "other: " + (text or "(no status)")


def fallback_mask(mode, health=None):
    """Boolean array: which steps are fallback steps (module doc). ``health`` NaN (not recorded)
    leaves the mode alone to decide."""
    mode = np.asarray(mode, dtype=float).reshape(-1)
    out = ~np.isin(mode, np.asarray(SOLVED_MODES, dtype=float))
    if health is not None:
        h = np.asarray(health, dtype=float).reshape(-1)
        out |= np.isfinite(h) & (h != HEALTH_OPTIMAL)
    return out


def fallback_summary(mode, health=None, status=None, solver=None):
    """{"steps", "fallback", "share", "causes": {cause: steps}} of a sequence of steps; causes in
    :data:`CAUSES` order (those seen), then the others by count. None for no steps."""
    fb = fallback_mask(mode, health)
    n = int(fb.size)
    if n == 0:
        return None
    status = list(status) if status is not None else [""] * n
    solver = list(solver) if solver is not None else [""] * n
    counts = collections.Counter(fallback_cause(status[i], bool(solver[i])) for i in np.nonzero(fb)[0])
    order = [c for c in CAUSES if c in counts] + sorted((c for c in counts if c not in CAUSES),
                                                       key=lambda c: (-counts[c], c))
    return {"steps": n, "fallback": int(fb.sum()), "share": float(fb.mean()),
            "causes": collections.OrderedDict((c, counts[c]) for c in order)}


def causes_text(causes):
    """"timeout 3, busy 1" (every cause of :data:`CAUSES` shown, 0 included, then the others)."""
    parts = ["%s %d" % (c, causes.get(c, 0)) for c in CAUSES]
    parts += ["%s %d" % (c, k) for c, k in causes.items() if c not in CAUSES]
    return ", ".join(parts)


def edge_cpu(resources):
    """The edge's CPU [% of one core] from run.yaml ``resources`` (rows {"process", "cpu_percent",
    ...}): {"edge": sum over edge/*, "master": sum over roscore_edge/*, "processes": {edge/*: %}}.
    None without an edge process among them (a real flight's bags, a run without the runner)."""
    rows = [r for r in (resources or []) if isinstance(r, dict)]
    procs = collections.OrderedDict()
    master = 0.0
    for r in rows:
        name = str(r.get("process", ""))
        try:
            cpu = float(r.get("cpu_percent", 0.0))
        except (TypeError, ValueError):
            continue
        if not np.isfinite(cpu):
            continue
        if name.startswith(EDGE_PREFIX):
            procs[name] = procs.get(name, 0.0) + cpu
        elif name.startswith(MASTER_PREFIX):
            master += cpu
    if not procs:
        return None
    return {"edge": float(sum(procs.values())), "master": float(master), "processes": dict(procs)}


def machine_load(machine, resources):
    """What else ran during the flight [% of one core], from run.yaml ``machine`` (the mission
    runner's /proc/stat over the flight) and ``resources``: {"machine": every process, "run": this
    run's processes, "others": the rest (another job, a benchmark's load; never below 0), "steal":
    the hypervisor's, "cores"}; None without ``machine``. A run whose "others" is large was timed
    on a busy machine."""
    if not isinstance(machine, dict) or machine.get("cpu_percent") is None:
        return None
    ours = 0.0
    for r in resources or []:
        try:
            ours += float(r.get("cpu_percent", 0.0)) if isinstance(r, dict) else 0.0
        except (TypeError, ValueError):
            continue
    total = float(machine["cpu_percent"])
    return {"machine": total, "run": ours, "others": max(0.0, total - ours),
            "steal": float(machine.get("steal_percent") or 0.0), "cores": machine.get("cores")}
