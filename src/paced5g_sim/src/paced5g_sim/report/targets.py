"""The paper's Table II and the issue's targets, and the checks of a report's runs against them.

The targets are a benchmark printed in the report, not CI gates: a miss is shown as **no**.
"""
from __future__ import annotations

from paced5g_sim.report.fmt import met, num
from paced5g_sim.report.loop import causes_text

# Paper Table II (hardware flight, ~67 ms closed-loop delay), centimetres.
PAPER_TABLE2 = {
    "with": {"x": 4.46, "y": 3.75, "z": 0.90, "euc": 5.70},
    "without": {"x": 6.45, "y": 32.99, "z": 2.28, "euc": 33.55},
    "estimation": {"x": 0.49, "y": 0.50, "z": 0.11, "euc": 0.69},
}
ROW_TITLES = {"with": "with estimator", "without": "without estimator", "estimation": "estimation error"}
TARGET_EUC_WITH = 0.020  # [m] on the realistic mismatch preset (issue 11; was 3 cm on the model's twin)
TARGET_ESTIMATION = 0.005  # [m]
TARGET_RATIO = 5.0
TARGET_TAU_REL = 0.10
TARGET_RATE, TARGET_RATE_TOL = 30.0, 2.0
TARGET_MISS_SHARE = 0.005
TARGET_FALLBACK_SHARE = 0.01
TARGET_EDGE_CPU = 35.0  # [% of one core] the edge stack of one drone
TARGET_LAT_P50, TARGET_LAT_P99 = 0.010, 0.020
TARGET_RECOVERY = 2.0  # [s]


def first_euc(runs, metrics, kind, key):
    """Euclidean RMS [m] of ``key`` ("tracking", "estimation") of the first run of ``kind``
    that has it: the one a group's targets and the cross-profile table compare."""
    for run in runs:
        v = metrics[run.name][key]
        if run.kind == kind and v:
            return v["euc"]
    return None


def best_of(runs, metrics):
    """{"with", "without", "estimation"} Euclidean RMS [m] a group's summary targets check."""
    return {"with": first_euc(runs, metrics, "with", "tracking"),
            "without": first_euc(runs, metrics, "without", "tracking"),
            "estimation": first_euc(runs, metrics, "with", "estimation")}


def _summary_rows(best):
    rows = []
    w, wo, est = best.get("with"), best.get("without"), best.get("estimation")
    if w is not None:
        rows.append(("Euclidean RMS with estimator <= %.1f cm (paper 5.70)" % (100 * TARGET_EUC_WITH), num(w, 100, unit=" cm"),
                     met(w <= TARGET_EUC_WITH + 1e-9)))   # 1 nm: a value printed as the bound meets it
    if est is not None:
        rows.append(("estimation error RMS <= 0.5 cm (paper 0.69)", num(est, 100, unit=" cm"), met(est <= TARGET_ESTIMATION)))
    if w and wo is not None:
        rows.append(("without estimator >= 5x worse (paper 5.9x)", "%.1fx" % (wo / w), met(wo / w >= TARGET_RATIO)))
    return rows


def _ms(x):
    return num(x, 1e3, 1, " ms")


def _delay_rows(name, d):
    """tau_hat against the link's true mean, and against link + the edge's own share (d3)."""
    rows = []
    rel = d.get("tau_hat_rel_error")
    if rel is not None:
        rows.append(("%s: tau_hat within 10%% of the link's true mean" % name,
                     "%s vs %s (%+.1f%%)" % (_ms(d["tau_hat_final"]), _ms(d["link"]["closed_loop"]), 100 * rel),
                     met(abs(rel) <= TARGET_TAU_REL)))
    rel_cl = d.get("tau_hat_rel_error_closed_loop")
    if rel_cl is not None:
        rows.append(("%s: tau_hat within 10%% of link + the edge's own share (d3)" % name,
                     "%s vs %s + %s (%+.1f%%)" % (_ms(d["tau_hat_final"]), _ms(d["link"]["closed_loop"]),
                                                  _ms(d["edge_share"]), 100 * rel_cl),
                     met(abs(rel_cl) <= TARGET_TAU_REL)))
    return rows


def fallback_row(name, fb):
    """The fallback target's row of a run's report.loop fallback summary ``fb``."""
    return ("%s: fallback steps < %g%% (mode not solved or health not OPTIMAL)" % (name, 100 * TARGET_FALLBACK_SHARE),
            "%d of %d (%.2f%%): %s" % (fb["fallback"], fb["steps"], 100 * fb["share"], causes_text(fb["causes"])),
            met(fb["share"] < TARGET_FALLBACK_SHARE))


def edge_cpu_row(name, cpu):
    """The edge CPU target's row of a run's report.loop edge CPU ``cpu``."""
    return ("%s: edge stack CPU <= %g %% of one core (edge graph's processes, roscore apart)" % (name, TARGET_EDGE_CPU),
            "%.1f %% (roscore %.1f %%)" % (cpu["edge"], cpu["master"]), met(cpu["edge"] <= TARGET_EDGE_CPU))


def _loop_rows(name, m):
    """Command rate, deadline misses, fallback steps, the edge's odometry-to-command latency and CPU."""
    rows = []
    rate = (m["commands"].get("edge") or {}).get("mean")
    if rate is not None:
        rows.append(("%s: cmd_stamped at 30 +- 2 Hz" % name, num(rate, 1, 2, " Hz"),
                     met(abs(rate - TARGET_RATE) <= TARGET_RATE_TOL)))
    ss = m["solver_stats"]
    if ss is not None:
        rows.append(("%s: deadline misses < 0.5%%" % name, "%d of %d (%.2f%%)" % (
            ss["deadline_missed"], ss["steps"], 100 * ss["deadline_miss_share"]),
            met(ss["deadline_miss_share"] < TARGET_MISS_SHARE)))
    if m.get("fallback") is not None:
        rows.append(fallback_row(name, m["fallback"]))
    lat = m.get("odom_to_command")
    if lat is not None:
        rows.append(("%s: odometry-to-command at the edge p50 <= 10 ms, p99 <= 20 ms (from %s)" % (name, lat["source"]),
                     "%s / %s" % (num(lat["p50"], 1e3, 1, " ms"), num(lat["p99"], 1e3, 1, " ms")),
                     met(lat["p50"] <= TARGET_LAT_P50 and lat["p99"] <= TARGET_LAT_P99)))
    if m.get("edge_cpu") is not None:
        rows.append(edge_cpu_row(name, m["edge_cpu"]))
    return rows


def _throw_rows(name, m):
    rows = []
    r_d = m["r_d"]
    for i, th in enumerate(m["throws"]):
        d = th["min_distance"]
        rows.append(("%s throw %d: min UAV-ball distance >= r_d%s" % (name, i + 1, "" if r_d is None else " = %.2f m" % r_d),
                     num(d, 100, 1, " cm"), met(None if (d is None or r_d is None) else d >= r_d)))
        rec = th.get("recovery")
        rows.append(("%s throw %d: back within 10 cm within 2 s" % (name, i + 1),
                     "not recovered" if rec is None else num(rec, 1, 2, " s"),
                     met(rec is not None and rec <= TARGET_RECOVERY)))
    return rows


def target_table(runs, metrics):
    """Markdown lines of a link profile group's target checks ([] when nothing to check)."""
    rows = _summary_rows(best_of(runs, metrics))
    for run in runs:
        m = metrics[run.name]
        rows += _delay_rows(run.name, m["delay"]) + _loop_rows(run.name, m) + _throw_rows(run.name, m)
    if not rows:
        return []
    return ["| target | measured | met |", "|---|---|---|"] + ["| %s | %s | %s |" % r for r in rows]
