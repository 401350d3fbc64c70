"""bench_edge.py's pure parts: counter windows, shares, CPU, the targets, the verdict and tables."""
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench"))
import edge_targets as T  # noqa: E402  (a benchmark's module, not a package module)

from paced5g_control import latency  # noqa: E402


def line(t, **mpc):
    return {"t": t, "status": {"mpc": mpc, "optimizer": {"solves": int(t)}}}


def good(**over):
    r = {"steps": 600, "fallback_share": 0.005, "miss_share": 0.0, "e2e_p50": 0.0089, "e2e_p99": 0.0195,
         "stack_cpu": 30.0, "master_cpu": 2.0, "hops": {}, "cpu": {}}
    r.update(over)
    return r


def test_window_counters_take_the_reports_nearest_the_ends():
    lines = [line(10.0, steps=0, sent=0), line(11.0, steps=30, sent=30, health_optimal=29, deadline_missed=0),
             {"t": 11.5, "status": {"state_estimator": {"odometry": 5}}},
             line(12.0, steps=60, sent=60, health_optimal=58, deadline_missed=1, optimizer_timeout=1),
             line(13.0, steps=90, sent=89, health_optimal=85, deadline_missed=3, optimizer_timeout=2,
                  optimizer_busy=1, optimizer_unsolved=1)]
    d = T.window_counters(lines, 11.2, 13.4)
    assert d == {"steps": 60, "sent": 59, "health_optimal": 56, "deadline_missed": 3, "optimizer_timeout": 2,
                 "optimizer_busy": 1, "optimizer_unsolved": 1}
    steps, fallback, miss, causes = T.mpc_shares(d)
    assert steps == 60
    assert fallback == pytest.approx(3 / 59.0)
    assert miss == pytest.approx(3 / 60.0)
    assert dict(causes) == {"timeout": 2, "busy": 1, "stale": 0, "failure": 1}
    # before the first report: the first one counts; no mpc at all: None
    assert T.counters_at(lines, "mpc", 0.0)["steps"] == 0
    assert T.window_counters([{"t": 1.0, "status": {}}], 0.0, 2.0) is None
    assert T.mpc_shares(None) == (0, None, None, {})


def test_received_fallback_counts_mode_and_health_in_the_window():
    cmds = [(0.5, 0, 0), (1.0, 0, 0), (1.1, 1, 1), (1.2, 0, 2), (1.3, 3, 0), (2.5, 1, 1)]
    n, share = T.received_fallback(cmds, 1.0, 2.0)
    assert n == 4 and share == pytest.approx(0.5)      # shifted/degraded and blind, of 4
    assert T.received_fallback(cmds, 5.0, 6.0) == (0, None)


def test_cpu_percent_and_groups():
    before = {"mpc": (10, 1.0), "optimizer": (11, 2.0), "roscore": (5, 0.5), "rosmaster": (6, 0.2)}
    after = {"mpc": (10, 3.0), "optimizer": (99, 0.1), "roscore": (5, 0.9), "rosmaster": (6, 0.6)}
    cpu = T.cpu_percent(before, after, 20.0)
    assert cpu["mpc"] == pytest.approx(10.0)
    assert cpu["optimizer"] is None                       # respawned: another pid
    assert T.group_cpu(cpu, T.MASTER) == pytest.approx(4.0)
    assert T.group_cpu(cpu, T.STACK) is None              # a part unknown: the sum is too
    assert T.group_cpu({"mpc": 10.0}, T.STACK) == pytest.approx(10.0)
    assert T.group_cpu({}, T.STACK) is None


def test_judge_limits_strict_and_inclusive():
    assert T.met(good())
    assert T.met(good(e2e_p50=0.010, e2e_p99=0.020, stack_cpu=35.0))     # "<=" targets hold at the limit
    assert not T.met(good(fallback_share=0.01))                           # "<" targets do not
    assert not T.met(good(miss_share=0.005))
    assert not T.met(good(e2e_p99=0.0201))
    assert not T.met(good(stack_cpu=35.1))
    judged = {j.name: j for j in T.judge(good(e2e_p50=None))}
    assert not judged["odom->cmd p50"].ok and judged["odom->cmd p50"].text == "n/a"   # unmeasured is not met
    assert judged["odom->cmd p99"].ok and judged["odom->cmd p99"].text == "19.50 ms"


def test_drones_per_edge_counts_consecutive_met_n():
    ok, bad = [good()], [good(stack_cpu=50.0)]
    assert T.drones_per_edge({1: ok, 2: ok * 2, 3: ok * 3, 4: ok + bad + ok + ok}) == 3
    assert T.drones_per_edge({1: bad}) == 0
    assert T.drones_per_edge({}) == 0
    assert T.drones_per_edge({2: ok * 2, 3: ok * 3}) == 0       # N = 1 not run: nothing is shown
    assert T.drones_per_edge({1: ok, 3: ok * 3}) == 1           # a gap ends the count


def test_tables_show_values_na_and_which_target_missed():
    hops = {name: latency.HopStats(0, None, None, None) for name in latency.HOP_NAMES}
    hops["end_to_end"] = latency.HopStats(590, 0.0089, 0.0195, 0.0093)
    results = [good(hops=hops, cpu={"mpc": 12.34, "optimizer": None, "roscore": 1.0}),
               good(e2e_p99=None, fallback_share=0.02)]
    text = "\n".join(T.summary_table(2, results))
    assert "N = 2" in text and "fallback steps < 1%" in text and "odom->cmd p99 <= 20ms" in text
    rows = [ln for ln in text.splitlines() if ln.split()[0] in ("d0", "d1")]
    assert rows[0].split()[-1] == "met"
    assert rows[1].endswith("MISSED: fallback steps, odom->cmd p99")
    assert rows[1].split()[2] == "2.00"                         # fallback % column
    hop = "\n".join(T.hop_table(results, latency.HOP_NAMES))
    assert "8.9/19.5 (590)" in hop and "n/a (0)" in hop
    cpu = "\n".join(T.cpu_table(results))
    assert "12.3" in cpu and "respawn" in cpu
    assert "timeout" not in T.causes_line(results)            # no causes known: n/a
    assert T.causes_line([good(causes={"timeout": 2, "busy": 0})]).endswith("d0 timeout 2, busy 0")


def test_median_over_runs_per_number_hop_and_process():
    def hop(n, p50, p99):
        return {"end_to_end": latency.HopStats(n, p50, p99, p50), "solver": latency.HopStats(0, None, None, None)}
    runs = [good(e2e_p99=0.030, stack_cpu=30.0, hops=hop(600, 0.008, 0.030), cpu={"mpc": 6.0, "optimizer": None},
                 causes={"timeout": 1, "busy": 0, "stale": 0, "failure": 0}),
            good(e2e_p99=0.018, stack_cpu=36.0, hops=hop(590, 0.007, 0.018), cpu={"mpc": 7.0, "optimizer": 8.0},
                 causes={"timeout": 2, "busy": 1, "stale": 0, "failure": 0}),
            good(e2e_p99=0.019, stack_cpu=None, hops=hop(610, 0.009, 0.019), cpu={"mpc": 9.0, "optimizer": 7.0},
                 causes={"timeout": 0, "busy": 0, "stale": 0, "failure": 0})]
    m = T.median_result(runs)
    assert m["runs"] == 3 and m["steps"] == 1800
    assert m["e2e_p99"] == pytest.approx(0.019)             # one slow run of three does not decide
    assert m["stack_cpu"] == pytest.approx(33.0)            # the runs that measured it
    assert m["hops"]["end_to_end"] == latency.HopStats(1800, 0.008, 0.019, 0.008)
    assert m["hops"]["solver"] == latency.HopStats(0, None, None, None)
    assert m["cpu"] == {"mpc": 7.0, "optimizer": 7.5}
    assert m["causes"] == {"timeout": 3, "busy": 1, "stale": 0, "failure": 0}
    assert T.met(m) and not T.met(runs[0])


def test_median_keeps_the_runs_that_measured_when_one_did_not():
    hops = {"end_to_end": latency.HopStats(600, 0.008, 0.018, 0.008)}
    m = T.median_result([{}, good(hops=hops, cpu={"mpc": 6.0}), good(e2e_p99=0.016, hops=hops, cpu={"mpc": 8.0})])
    assert m["e2e_p99"] == pytest.approx((0.0195 + 0.016) / 2) and m["stack_cpu"] == pytest.approx(30.0)
    assert m["hops"]["end_to_end"] == latency.HopStats(1200, 0.008, 0.018, 0.008)
    assert m["cpu"] == {"mpc": 7.0}
    assert not T.met(m)                                      # one of the runs measured nothing
    assert [j.name for j in T.judge(m) if not j.ok] == ["every run measured"]
    assert T.met(T.median_result([good(), good()]))
