"""The mission runner's pieces without ROS: the one process helper and the flight's bookkeeping."""
import json
import math
import os
import sys
import threading
import time

import pytest
import yaml

from paced5g_sim import topics
from paced5g_sim.mission import RunSpec, lap_time, procs
from paced5g_sim.mission.flight import Flight, Site, launch_args
from paced5g_sim.mission.plan import mission_run, mission_runs
from paced5g_sim.mission.runner import edge_site, trace_dir

# A leader that ignores nothing, a child that ignores SIGINT, and a grandchild in a session of
# its own (as roslaunch starts its nodes): stop() must leave none of them.
TREE = r"""
import os, signal, subprocess, sys, time
out = sys.argv[1]
child = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)"])
orphan = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], start_new_session=True)
with open(out, "w") as f:
    f.write("%d %d" % (child.pid, orphan.pid))
time.sleep(60)
"""


def test_stop_leaves_no_descendant_behind(tmp_path):
    pids = tmp_path / "pids"
    p = procs.start([sys.executable, "-c", TREE, str(pids)], dict(os.environ), str(tmp_path / "tree.log"))
    assert procs.wait_until(lambda: pids.exists() and pids.read_text(), 10.0, 0.05)
    child, orphan = (int(x) for x in pids.read_text().split())
    t0 = time.monotonic()
    procs.stop(p, timeouts=(2.0, 1.0, 1.0))
    assert time.monotonic() - t0 < 10.0
    assert p.returncode is not None and not procs.alive(child) and not procs.alive(orphan)
    procs.stop(p)  # stopping again is harmless


def test_group_logs_dead_and_stop_all(tmp_path):
    with procs.ProcessGroup(str(tmp_path / "logs")) as pg:
        pg.start("quick", [sys.executable, "-c", "print('hello')"])
        slow = pg.start("slow", [sys.executable, "-c", "import time; time.sleep(60)"])
        assert procs.wait_until(lambda: pg.dead(), 10.0, 0.05) == [("quick", 0)]
        assert "slow/" in " ".join(pg.usage())
    assert slow.returncode is not None and not pg.procs
    assert (tmp_path / "logs" / "quick.log").read_text().strip() == "hello"


def test_waiting():
    assert procs.wait_until(lambda: 0, 0.05, 0.01) == 0
    with pytest.raises(TimeoutError, match="the thing"):
        procs.wait_for(lambda: False, 0.05, "the thing", interval=0.01)
    assert procs.free_port() > 0


class FakeGroup:
    log_dir = "logs"

    def __init__(self):
        self.started, self.stopped, self.ended = [], [], []

    def start(self, name, argv, env):
        self.started.append((name, argv, env))

    def stop(self, name):
        self.stopped.append(name)

    def dead(self):
        return self.ended


def test_flight_commands_come_from_the_registry_and_the_site(tmp_path):
    g = FakeGroup()
    fl = Flight(g, str(tmp_path), "t")
    site = Site({"A": "1"}, ("ip", "netns", "exec", "ns"))
    fl.record(site, "edge")
    fl.onboard(site, "scenario2", "/k", "10.0.0.1", 47100, {"driver": "crazyflie"})
    (name, argv, env), (_, launch, _) = g.started
    assert name == "rosbag_edge" and env == {"A": "1"} and argv[:4] == ["ip", "netns", "exec", "ns"]
    assert argv[argv.index("-O") + 1] == str(tmp_path / "edge.bag")
    assert argv[-len(topics.recorded("edge")):] == topics.recorded("edge")
    assert "driver:=crazyflie" in launch and "scenario:=scenario2" in launch and "edge_port:=47100" in launch
    assert launch_args({"a": True, "b": "", "c": 2}) == ["a:=true", "c:=2"]
    fl.close_bags()
    assert g.stopped == ["rosbag_edge"]


def test_live_needs_commands_down_and_odometry_up(tmp_path):
    g = FakeGroup()
    fl = Flight(g, str(tmp_path), "t")
    with pytest.raises(TimeoutError):
        fl.wait_live(0.5)
    stop = threading.Event()

    def counters():  # the link emulator's stats file: 40 datagrams/s each way
        t0 = time.monotonic()
        while not stop.is_set():
            n = int(40 * (time.monotonic() - t0))
            with open(fl.stats_file, "w") as f:
                json.dump({"up": {"delivered": n}, "down": {"delivered": n}}, f)
            time.sleep(0.05)

    writer = threading.Thread(target=counters)
    writer.start()
    try:
        assert fl.wait_live(5.0) >= 1.0
        g.ended.append(("onboard", 1))
        with pytest.raises(RuntimeError, match="onboard"):
            fl.fly(1.0)
    finally:
        stop.set()
        writer.join()
    g.ended.clear()
    fl.fly(0.1)
    meta = fl.write_run({"name": "t"})
    on_disk = yaml.safe_load(open(os.path.join(str(tmp_path), "run.yaml")))
    assert on_disk == meta and meta["link"]["up"]["delivered"] > 0 and meta["end_wall_time"] >= meta["live_wall_time"]


def test_flight_time_is_hold_plus_a_lap_of_the_shipped_shape():
    from paced5g_control.config_files import shipped

    traj = shipped().trajectory_generator
    assert lap_time("fast_circle") == pytest.approx(2 * math.pi * traj.radius / traj.speed)
    assert RunSpec("x", hold=3.0).flight_time() == pytest.approx(3.0 + lap_time("fast_circle") + 2.0)
    assert RunSpec("x", duration=7.0).flight_time() == 7.0


def test_the_edge_site_names_an_empty_trace_directory_only_when_tracing(tmp_path):
    run_dir = str(tmp_path / "run")
    stale = tmp_path / "run" / "trace" / "mpc-1.csv"    # the last run's marks in the same directory
    stale.parent.mkdir(parents=True)
    stale.write_text("step,1,0,1.0\n")
    site = Site({"A": "1", "PACED5G_TRACE": "/elsewhere"}, ("prefix",))
    traced = edge_site(site, run_dir)
    assert traced.env == {"A": "1", "PACED5G_TRACE": trace_dir(run_dir)} and traced.prefix == ("prefix",)
    assert os.listdir(trace_dir(run_dir)) == []
    assert edge_site(site, run_dir, trace=False).env == {"A": "1"} and site.env["PACED5G_TRACE"] == "/elsewhere"
    assert RunSpec("x").trace is True


def test_the_mission_plan_is_what_the_benchmark_flies():
    quick, full = mission_runs(quick=True), mission_runs()
    assert [r.name for r in quick] == ["s1_estimator", "s1_no_estimator", "s1_no_observer", "s2_obstacle"]
    assert len(full) == 4 + 2 * 3 and full[:4] == quick
    s1 = mission_run("s1_estimator", solver="ipopt")
    assert (s1.scenario, s1.compensation, s1.disturbance, s1.link_profile, s1.solver) == (
        "scenario1", True, True, "default", "ipopt")
    assert not mission_run("s1_no_observer").disturbance and not mission_run("s1_no_estimator").compensation
    with pytest.raises(ValueError, match="nothing"):
        mission_run("nothing")


NODE_TREE = r"""
import subprocess, sys, time
kids = [subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "__name:=%s" % n]) for n in sys.argv[1:]]
time.sleep(60)
"""


def test_a_node_is_found_by_its_ros_name_under_its_launch_and_killed_like_a_crash(tmp_path):
    with procs.ProcessGroup(str(tmp_path / "logs")) as pg:
        launch = pg.start("edge", [sys.executable, "-c", NODE_TREE, "mpc", "optimizer"])
        assert procs.wait_until(lambda: pg.node_pids("edge", "optimizer"), 10.0, 0.05)
        (opt,) = pg.node_pids("edge", "optimizer")
        assert pg.node_pids("edge", "mpc") != [opt] and pg.node_pids("edge", "udp_tunnel") == []
        assert procs.kill([opt]) == [opt]
        assert procs.wait_until(lambda: not pg.node_pids("edge", "optimizer"), 10.0, 0.05)   # zombies do not count
        assert launch.poll() is None and pg.dead() == []      # the node died, not the launch
        signalled = pg.kill_tree("edge")
        assert launch.pid in signalled and len(signalled) == 2  # the launch and the mpc left
        assert procs.wait_until(lambda: pg.dead(), 10.0, 0.05) == [("edge", -9)]


def test_restart_runs_the_same_command_again_and_transient_ones_are_not_dead(tmp_path):
    with procs.ProcessGroup(str(tmp_path / "logs")) as pg:
        env = dict(os.environ, WORD="again")
        pg.start("core", [sys.executable, "-c", "import os; print(os.environ['WORD'])"], env)
        pg.start("once", [sys.executable, "-c", "pass"], transient=True)
        assert procs.wait_until(lambda: pg.dead(), 10.0, 0.05) == [("core", 0)]
        p = pg.restart("core")
        p.wait(10.0)
        assert pg.proc("core") is p and [n for n, _ in pg.procs].count("core") == 1
        assert pg.dead() == [("core", 0)]                    # the once-only tool never shows up
    assert (tmp_path / "logs" / "core.log").read_text().split() == ["again", "again"]


class SupervisedGroup(FakeGroup):
    """A FakeGroup whose processes can die and be restarted."""

    def restart(self, name):
        self.started.append((name, "restart", None))
        self.ended = [e for e in self.ended if e[0] != name]


def test_fly_runs_events_on_time_restarts_the_supervised_and_tolerates_what_it_was_told(tmp_path):
    g = SupervisedGroup()
    fl = Flight(g, str(tmp_path), "t", log=lambda *_: None)
    calls, restarted = [], []
    t0 = time.monotonic()

    def kill_core():
        calls.append(time.monotonic() - t0)
        g.ended.append(("roscore_edge", -9))
        g.ended.append(("edge", 1))
        return {"fault": "kill"}

    fl.fly(1.0, events=[(0.3, kill_core)], supervised={"roscore_edge": lambda: restarted.append(1)},
           tolerate=("edge",))
    assert len(calls) == 1 and 0.3 <= calls[0] < 0.6
    assert restarted == [1] and ("roscore_edge", "restart", None) in g.started
    assert [r["name"] for r in fl.meta["restarts"]] == ["roscore_edge"]
    assert [(e["name"], e["returncode"]) for e in fl.meta["ended"]] == [("edge", 1)]
    ev = fl.meta["events"][0]
    assert ev["fault"] == "kill" and ev["at"] == 0.3 and ev["wall_time"] >= fl.meta["live_wall_time"]
    g.ended.append(("onboard", 1))
    with pytest.raises(RuntimeError, match="onboard"):
        fl.fly(0.5, tolerate=("edge",))


def test_the_machines_cpu_counts_a_busy_child():
    busy = procs.start([sys.executable, "-c", "while True: pass"], dict(os.environ), os.devnull)
    try:
        before, t0 = procs.machine_usage(), time.monotonic()
        time.sleep(1.0)   # a measurement span, not a synchronisation
        after, t1 = procs.machine_usage(), time.monotonic()
    finally:
        procs.stop(busy)
    busy_share = (after[0] - before[0]) / (t1 - t0)
    assert busy_share >= 0.8 and 0.0 <= after[1] - before[1] <= after[0] - before[0]   # a core's worth at least
