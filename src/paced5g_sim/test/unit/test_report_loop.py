"""The real-time loop's metrics on plain data (no ROS): fallback steps, their causes, the edge's CPU, their rows."""
import math

import numpy as np
import pytest

from paced5g_msgs.modes import (
    HEALTH_BLIND,
    HEALTH_DEGRADED,
    HEALTH_OPTIMAL,
    MODE_HOVER,
    MODE_OPTIMAL,
    MODE_SHIFTED,
    MODE_UNCOMPENSATED,
)
from paced5g_sim.report import loop as L
from paced5g_sim.report import targets as TG


@pytest.mark.parametrize("status, answered, cause", [
    ("optimizer_timeout", False, "timeout"),
    ("optimizer_busy", False, "busy"),
    ("state_stale", False, "stale"),
    ("optimizer_failure", True, "failure"),
    ("optimizer_unsolved: max_iter (2)", True, "failure"),   # the first word decides
    ("timeout", False, "timeout"),                           # a short spelling of the same cause
    ("max_iter (2)", True, "failure"),                       # the solver's own status on an answered step
    ("max_iter (2)", False, "other: max_iter (2)"),
    ("no_state", False, "other: no_state"),
    ("", False, "other: (no status)"),
    (None, False, "other: (no status)"),
])
def test_a_fallback_step_is_classified_by_its_status(status, answered, cause):
    assert L.fallback_cause(status, answered) == cause


def test_fallback_steps_are_unsolved_modes_or_unhealthy_commands():
    mode = [MODE_OPTIMAL, MODE_SHIFTED, MODE_HOVER, MODE_UNCOMPENSATED, MODE_OPTIMAL, MODE_UNCOMPENSATED]
    health = [HEALTH_OPTIMAL, HEALTH_DEGRADED, HEALTH_BLIND, HEALTH_OPTIMAL, HEALTH_BLIND, HEALTH_DEGRADED]
    assert L.fallback_mask(mode, health).tolist() == [False, True, True, False, True, True]
    # a bag recorded before the health field (NaN): the mode alone decides
    assert L.fallback_mask(mode, [math.nan] * 6).tolist() == [False, True, True, False, False, False]
    assert L.fallback_mask(mode).tolist() == [False, True, True, False, False, False]


def test_fallback_share_and_causes_of_a_flight():
    n = 405
    mode = np.full(n, MODE_OPTIMAL)
    health = np.full(n, HEALTH_OPTIMAL)
    status, solver = ["0"] * n, ["rti_hpipm"] * n
    for k, st in ((10, "optimizer_timeout"), (11, "optimizer_busy"), (200, "optimizer_timeout"),
                  (300, "state_stale"), (301, "weird_reason")):
        mode[k], health[k], status[k], solver[k] = MODE_SHIFTED, HEALTH_DEGRADED, st, ""
    s = L.fallback_summary(mode, health, status, solver)
    assert s["steps"] == n and s["fallback"] == 5 and s["share"] == pytest.approx(5 / n)
    # the causes first, in their order, then the others
    assert list(s["causes"].items()) == [("timeout", 2), ("busy", 1), ("stale", 1), ("other: weird_reason", 1)]
    assert L.causes_text(s["causes"]) == "timeout 2, busy 1, stale 1, failure 0, other: weird_reason 1"
    assert L.fallback_summary([], [], [], []) is None
    clean = L.fallback_summary(np.zeros(30), np.zeros(30))
    assert clean["fallback"] == 0 and clean["causes"] == {}
    assert L.causes_text(clean["causes"]) == "timeout 0, busy 0, stale 0, failure 0"


RESOURCES = [
    {"process": "edge/mpc", "cpu_percent": 8.5, "rss_peak_mib": 51.4},
    {"process": "edge/optimizer", "cpu_percent": 11.9, "rss_peak_mib": 76.1},
    {"process": "edge/roslaunch", "cpu_percent": 0.2, "rss_peak_mib": 61.5},
    {"process": "edge/state_estimator", "cpu_percent": 15.9, "rss_peak_mib": 52.4},
    {"process": "edge/udp_tunnel", "cpu_percent": 6.7, "rss_peak_mib": 57.1},
    {"process": "onboard/crazyflie_sim", "cpu_percent": 11.0, "rss_peak_mib": 50.5},
    {"process": "rosbag_edge/record", "cpu_percent": 5.2, "rss_peak_mib": 21.7},
    {"process": "roscore_edge/rosmaster", "cpu_percent": 0.9, "rss_peak_mib": 49.4},
    {"process": "roscore_edge/rosout", "cpu_percent": 0.1, "rss_peak_mib": 11.3},
    {"process": "edge/bogus", "cpu_percent": "n/a"},
    "not a row",
]


def test_edge_cpu_sums_the_edge_graphs_processes_with_its_master_apart():
    cpu = L.edge_cpu(RESOURCES)
    assert cpu["edge"] == pytest.approx(8.5 + 11.9 + 0.2 + 15.9 + 6.7)
    assert cpu["master"] == pytest.approx(1.0)
    assert sorted(cpu["processes"]) == ["edge/mpc", "edge/optimizer", "edge/roslaunch", "edge/state_estimator",
                                        "edge/udp_tunnel"]
    assert L.edge_cpu([r for r in RESOURCES[5:] if isinstance(r, dict) and r["process"] != "edge/bogus"]) is None
    assert L.edge_cpu(None) is None


def test_the_target_rows_of_fallbacks_and_edge_cpu():
    just_under = {"steps": 1000, "fallback": 9, "share": 0.009, "causes": {"timeout": 6, "busy": 3}}
    title, value, ok = TG.fallback_row("s1", just_under)
    assert title.startswith("s1: fallback steps < 1%") and ok == "yes"
    assert value == "9 of 1000 (0.90%): timeout 6, busy 3, stale 0, failure 0"
    assert TG.fallback_row("s1", dict(just_under, fallback=10, share=0.010))[2] == "**no**"
    assert TG.edge_cpu_row("s1", {"edge": 35.0, "master": 1.2})[1:] == ("35.0 % (roscore 1.2 %)", "yes")
    assert TG.edge_cpu_row("s1", {"edge": 35.1, "master": 0.0})[2] == "**no**"


def test_the_machines_other_load_is_its_cpu_minus_the_runs_processes():
    ours = sum(r["cpu_percent"] for r in RESOURCES if isinstance(r, dict) and isinstance(r.get("cpu_percent"), float))
    load = L.machine_load({"cpu_percent": 190.0, "steal_percent": 4.5, "cores": 2}, RESOURCES)
    assert load["run"] == pytest.approx(ours) and load["others"] == pytest.approx(190.0 - ours)
    assert load["steal"] == 4.5 and load["cores"] == 2
    # the two measurements are sampled a moment apart: never a negative other load
    assert L.machine_load({"cpu_percent": 50.0}, RESOURCES)["others"] == 0.0
    assert L.machine_load(None, RESOURCES) is None and L.machine_load({"cpu_percent": None}, []) is None
