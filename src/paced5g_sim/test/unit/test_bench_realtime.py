"""bench_realtime.py's pure parts without a flight: medians, the targets of each condition, the table."""
import importlib.util
import os

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location("bench_realtime", os.path.join(HERE, "..", "..", "bench",
                                                                           "bench_realtime.py"))
B = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(B)


def flight(fallback, misses, p50, p99, cpu, causes=None, steps=400, source="trace"):
    return {"fallback_share": fallback, "fallback": round(fallback * steps), "steps": steps, "causes": causes or {},
            "deadline_miss_share": misses, "lat_p50": p50, "lat_p99": p99, "lat_source": source,
            "edge_cpu": cpu, "edge_master_cpu": 1.0, "edge_processes": {}, "rms_euc": 0.006, "others_cpu": 5.0,
            "steal": 0.0}


FLIGHTS = [
    ("idle", flight(0.0, 0.0, 0.0085, 0.0190, 33.0)),
    ("loaded", flight(0.015, 0.0025, 0.012, 0.028, 40.0, {"timeout": 4, "busy": 2})),
    ("idle", flight(0.005, 0.0025, 0.0090, 0.0250, 36.0, {"timeout": 2})),
    ("loaded", flight(0.030, 0.0125, 0.015, 0.045, 41.0, {"timeout": 9, "busy": 3}, source="bag")),
    ("idle", flight(0.0025, 0.0, 0.0095, 0.0195, 34.0, {"busy": 1})),
    ("loaded", None),   # a flight that failed: left out of the medians, shown as n/a
]


def test_medians_over_the_runs_of_each_condition():
    s = B.summarize(FLIGHTS)
    idle, loaded = s["idle"], s["loaded"]
    assert idle["runs"] == 3 and loaded["runs"] == 2
    assert idle["fallback_share"] == pytest.approx(0.0025) and idle["lat_p99"] == pytest.approx(0.0195)
    assert idle["edge_cpu"] == pytest.approx(34.0) and idle["deadline_miss_share"] == 0.0
    assert loaded["fallback_share"] == pytest.approx(0.0225) and loaded["lat_p99"] == pytest.approx(0.0365)
    assert idle["causes"] == {"timeout": 2, "busy": 1} and idle["steps"] == 1200
    assert loaded["causes"] == {"timeout": 13, "busy": 5} and loaded["lat_source"] == "bag/trace"


def test_each_condition_is_held_to_its_own_targets():
    v = {(c, k): ok for c, k, _, _, ok in B.verdicts(B.summarize(FLIGHTS))}
    assert v == {("idle", "fallback_share"): True, ("idle", "deadline_miss_share"): True,
                 ("idle", "lat_p50"): True, ("idle", "lat_p99"): True, ("idle", "edge_cpu"): True,
                 # loaded: fallback 2.25 % >= 2 %, misses 0.75 % < 1 %, p99 36.5 ms > 30 ms
                 ("loaded", "fallback_share"): False, ("loaded", "deadline_miss_share"): True,
                 ("loaded", "lat_p99"): False}
    # a bound is strict (<) or not (<=): exactly at it
    at = {"idle": dict(B.summarize(FLIGHTS)["idle"], fallback_share=0.01, edge_cpu=35.0)}
    v = {k: ok for _, k, _, _, ok in B.verdicts(at)}
    assert v["fallback_share"] is False and v["edge_cpu"] is True
    # nothing measured is a miss, not a pass
    assert not B.verdicts({"idle": dict(at["idle"], lat_p50=None)})[2][-1]


def test_the_table_shows_median_runs_target_and_verdict():
    lines = B.table(FLIGHTS, B.summarize(FLIGHTS))
    assert lines[0] == ("| metric | idle: median (runs) | target | met | loaded: median (runs) | target | met |")
    rows = {ln.split(" | ")[0][2:]: ln for ln in lines[2:]}
    assert rows["fallback steps"] == ("| fallback steps | 0.25 % (0.00, 0.50, 0.25) | < 1.00 % | yes | "
                                      "2.25 % (1.50, 3.00, n/a) | < 2.00 % | **no** |")
    assert rows["odometry-to-command p50"].endswith("| 13.5 ms (12.0, 15.0, n/a) |  |  |")
    assert "| edge stack CPU (% of one core) | 34.0 % (33.0, 36.0, 34.0) | <= 35.0 % | yes |" in rows[
        "edge stack CPU (% of one core)"]
    assert rows["fallback causes (all runs)"].startswith(
        "| fallback causes (all runs) | timeout 2, busy 1, stale 0, failure 0 of 1200 steps |  |  | timeout 13")
    assert all(ln.count("|") == 8 for ln in lines)   # seven cells every line


def test_an_idle_condition_on_a_busy_machine_is_pointed_out():
    s = B.summarize(FLIGHTS)
    assert B.notes(s) == []   # 5 % of a core besides the flight
    s["idle"]["others_cpu"] = 87.0
    assert "87 % of a core" in B.notes(s)[0]
