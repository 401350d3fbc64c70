"""The latency join on generated trace files: hop values, percentiles, missing and repeated marks."""
import math
import os

import numpy as np
import pytest

from paced5g_control import latency
from paced5g_msgs import trace

MS = 1e-3
# offsets [ms] of each mark of one command after its odometry's datagram was read (odom_rx)
CHAIN = (
    ("udp_tunnel", "odom_rx", 0.0), ("udp_tunnel", "odom_pub", 0.8), ("state_estimator", "odom_cb", 1.4),
    ("state_estimator", "predicted", 2.0), ("state_estimator", "published", 3.6), ("mpc", "state_cb", 4.4),
    ("mpc", "step", 4.8), ("mpc", "prepared", 5.55), ("mpc", "request", 6.05), ("optimizer", "solve_in", 7.0),
    ("optimizer", "solve_out", 13.3), ("mpc", "answer", 16.75), ("mpc", "published", 17.65),
    ("udp_tunnel", "cmd_in", 18.35), ("udp_tunnel", "cmd_out", 18.85),
)
ODOM_MARKS = {("udp_tunnel", "odom_rx"), ("udp_tunnel", "odom_pub"), ("state_estimator", "odom_cb"),
              ("state_estimator", "predicted"), ("state_estimator", "published"), ("mpc", "state_cb")}


def chain_rows(i, t0, slow=0.0, skip=()):
    """The marks of command i (odometry key 1000 + i, command key 5000 + i) starting at t0 [s];
    ``slow`` [ms] is added to the solve (and everything after it)."""
    odom, cmd = 1000 + i, 5000 + i
    rows = []
    for node, event, off in CHAIN:
        if (node, event) in skip:
            continue
        is_odom = (node, event) in ODOM_MARKS
        late = slow if off >= 13.3 else 0.0
        key, value = (odom, 0) if is_odom else (cmd, odom if event == "step" else 0)
        rows.append((node, event, key, value, t0 + (off + late) * MS))
    return rows


def write_trace(directory, rows, pid_of=None):
    """Write rows through the real Tracer (one file per node, as the processes do)."""
    by_node = {}
    for node, event, key, value, t in rows:
        by_node.setdefault(node, []).append((event, key, value, t))
    for node, marks in by_node.items():
        pid = (pid_of or {}).get(node, 4242)
        tr = trace.Tracer(os.path.join(str(directory), "%s-%d.csv" % (node, pid)), clock=lambda: 0.0, period=60.0)
        for event, key, value, t in marks:
            tr.mark(event, key, value, t)
        tr.close()


def test_one_command_gives_every_hop(tmp_path):
    write_trace(tmp_path, chain_rows(0, 100.0))
    rows = latency.commands(latency.load(str(tmp_path)))
    assert len(rows) == 1
    r = rows[0]
    assert (r["cmd"], r["odom"]) == (5000, 1000)
    expect = {"tunnel_rx_publish": 0.8, "to_estimator": 0.6, "prediction": 0.6, "estimator_publish": 1.6,
              "to_mpc": 0.8, "wait_for_step": 0.4, "alignment": 0.75, "request_building": 0.5,
              "service_round_trip": 10.7, "solver": 6.3, "service_transport": 4.4, "mpc_publish": 0.9,
              "to_tunnel": 0.7, "tunnel_out": 0.5, "end_to_end": 18.85,
              "edge_processing": 18.45}
    assert set(expect) == set(latency.HOP_NAMES)
    for name, ms in expect.items():
        assert r[name] == pytest.approx(ms * MS, abs=1e-8), name


def test_percentiles_over_many_commands(tmp_path):
    # 100 commands, the solve of command i slower by i/10 ms: end to end 18.85 + i/10 ms
    rows = []
    for i in range(100):
        rows += chain_rows(i, 100.0 + i * 0.0333, slow=i / 10.0)
    write_trace(tmp_path, rows)
    steps, summary = latency.join(str(tmp_path))
    assert steps == 100
    e2e = summary["end_to_end"]
    assert e2e.count == 100
    assert e2e.p50 == pytest.approx((18.85 + 4.95) * MS, abs=1e-7)     # median of 0 .. 9.9 ms extra
    assert e2e.p99 == pytest.approx((18.85 + 9.801) * MS, abs=1e-7)    # numpy's linear 99th percentile
    assert e2e.mean == pytest.approx((18.85 + 4.95) * MS, abs=1e-7)
    assert summary["tunnel_out"].p99 == pytest.approx(0.5 * MS, abs=1e-8)   # not touched by the slow solve
    assert summary["solver"].p50 == pytest.approx((6.3 + 4.95) * MS, abs=1e-7)


def test_missing_node_is_na_with_count_zero_and_does_not_stop_the_rest(tmp_path):
    rows = [r for i in range(10) for r in chain_rows(i, 100.0 + i * 0.0333) if r[0] != "optimizer"]
    write_trace(tmp_path, rows)
    steps, summary = latency.join(str(tmp_path))
    assert steps == 10
    assert summary["solver"] == latency.HopStats(0, None, None, None)
    assert summary["service_transport"].count == 0
    assert summary["service_round_trip"].count == 10
    assert summary["end_to_end"].p50 == pytest.approx(18.85 * MS, abs=1e-8)
    table = "\n".join(latency.format_table(summary, steps))
    assert "solver" in table and "n/a" in table and "(of 10 steps)" in table
    solver_line = [ln for ln in table.splitlines() if ln.startswith("solver ")][0]
    assert solver_line.split()[1:] == ["n/a", "n/a", "n/a", "0"]


def test_fallback_step_without_call_and_step_without_state(tmp_path):
    # command 0: a fallback (no request/answer, no optimizer); command 1: no state (odometry key 0)
    rows = chain_rows(0, 100.0, skip={("mpc", "request"), ("mpc", "answer"), ("optimizer", "solve_in"),
                                      ("optimizer", "solve_out")})
    rows += [("mpc", "step", 5001, 0, 100.1), ("mpc", "published", 5001, 0, 100.102),
             ("udp_tunnel", "cmd_in", 5001, 0, 100.103), ("udp_tunnel", "cmd_out", 5001, 0, 100.104)]
    write_trace(tmp_path, rows)
    r0, r1 = latency.commands(latency.load(str(tmp_path)))
    assert r0["service_round_trip"] is None and r0["mpc_publish"] is None
    assert r0["end_to_end"] == pytest.approx(18.85 * MS, abs=1e-8)
    assert r1["odom"] == 0 and r1["end_to_end"] is None and r1["wait_for_step"] is None
    assert r1["tunnel_out"] == pytest.approx(1 * MS, abs=1e-8)


def test_repeated_key_keeps_the_earliest_mark_across_files(tmp_path):
    # the obstacle's odometry has the uav's stamp: its datagram, read 0.3 ms later, must not count;
    # a respawned tunnel (another pid) marking the same command later must not either
    rows = chain_rows(0, 100.0)
    write_trace(tmp_path, rows)
    write_trace(tmp_path, [("udp_tunnel", "odom_rx", 1000, 0, 100.0003),
                           ("udp_tunnel", "cmd_out", 5000, 0, 100.5)], pid_of={"udp_tunnel": 777})
    (r,) = latency.commands(latency.load(str(tmp_path)))
    assert r["tunnel_rx_publish"] == pytest.approx(0.8 * MS, abs=1e-8)
    assert r["end_to_end"] == pytest.approx(18.85 * MS, abs=1e-8)


def test_window_selects_steps_by_their_time(tmp_path):
    rows = []
    for i in range(30):
        rows += chain_rows(i, 100.0 + i * 0.1)
    write_trace(tmp_path, rows)
    steps, summary = latency.join(str(tmp_path), t_from=101.0, t_to=101.95)
    # step marks at 100.0048 + 0.1 i: i = 10 .. 19 in the window
    assert steps == 10 and summary["end_to_end"].count == 10


def test_cut_and_foreign_lines_are_skipped(tmp_path):
    write_trace(tmp_path, chain_rows(0, 100.0))
    with open(os.path.join(str(tmp_path), "mpc-4242.csv"), "a") as f:
        f.write("step,5009,1009,100.9\nstep,50")     # a line cut by a kill
    with open(os.path.join(str(tmp_path), "notes.txt"), "w") as f:
        f.write("not a trace\n")
    rows = latency.commands(latency.load(str(tmp_path)))
    assert [r["cmd"] for r in rows] == [5000, 5009]
    assert rows[1]["end_to_end"] is None


def test_empty_directory_reports_na(tmp_path):
    steps, summary = latency.join(str(tmp_path))
    assert steps == 0
    assert all(s.count == 0 and s.p50 is None for s in summary.values())
    assert len(latency.format_table(summary)) == 1 + len(latency.HOP_NAMES)


def test_node_name_of_a_trace_file():
    assert latency.node_of("/x/udp_tunnel-123.csv") == "udp_tunnel"
    assert latency.node_of("state_estimator-9.csv") == "state_estimator"
    assert latency.node_of("odd-name.csv") == "odd-name"
    assert not math.isnan(latency.stats([0.001, None]).p50)


def test_every_odometry_counts_for_the_odometry_hops(tmp_path):
    # 100 Hz odometry, only every third one used by a step; the mpc not marked for the rest
    rows = []
    for i in range(30):
        chain = chain_rows(i, 100.0 + i * 0.01)
        rows += chain if i % 3 == 0 else [r for r in chain if (r[0], r[1]) in ODOM_MARKS]
    # an odometry the estimator saw without the tunnel's marks (it starts at odom_cb), slower
    rows += [("state_estimator", "odom_cb", 2000, 0, 100.5), ("state_estimator", "predicted", 2000, 0, 100.5021)]
    write_trace(tmp_path, rows)
    marks = latency.load(str(tmp_path))
    steps, per_cmd = latency.join(marks)
    n, per_odom = latency.join_odometry(str(tmp_path))
    assert steps == 10 and per_cmd["prediction"].count == 10
    assert n == 31
    assert tuple(per_odom) == latency.ODOMETRY_HOPS
    assert per_odom["prediction"].count == 31
    assert per_odom["prediction"].p50 == pytest.approx(0.6 * MS, abs=1e-8)
    assert per_odom["prediction"].p99 == pytest.approx((0.6 + 0.7 * 1.5) * MS, abs=1e-7)   # 30 x 0.6, 1 x 2.1
    assert per_odom["tunnel_rx_publish"].count == 30 and per_odom["to_mpc"].count == 30
    # the window is by the odometry's earliest mark
    assert latency.join_odometry(marks, 100.1, 100.295)[0] == 20


def test_arrival_gaps_show_what_the_link_adds_to_the_odometry_period(tmp_path):
    # 100 Hz odometry; one datagram 8 ms late holds the next one behind it (FIFO): a gap of 18 ms
    t = [100.0 + 0.01 * i for i in range(50)]
    t[20] += 0.008
    t[21] = t[20] + 0.0001
    rows = [("udp_tunnel", "odom_rx", 1000 + i, 0, ti) for i, ti in enumerate(t)]
    rows.append(("udp_tunnel", "odom_rx", 1005, 0, 101.0))     # the same key again (obstacle): earliest counts
    g = latency.arrival_gaps(latency.from_rows(rows))
    assert g.count == 49
    assert g.p50 == pytest.approx(0.010, abs=1e-9)
    assert max(np.diff(t)) == pytest.approx(0.018) and 0.012 < g.p99 < 0.018
    assert latency.arrival_gaps(latency.from_rows(rows[:1])).count == 0
