"""One simulated PACED-5G run on one machine: two ROS graphs joined only by the link emulator.

Edge graph (own master): control nodes + edge tunnel endpoint (paced5g_control's edge.launch).
Onboard graph (own master): onboard tunnel endpoint + Crazyflie simulator (paced5g_sim's
onboard.launch). Between them: the link emulator, a plain UDP relay. Each graph is recorded to
its own bag; the run directory then holds everything the report needs: ``edge.bag``,
``onboard.bag``, ``link.json``, ``run.yaml``, ``logs/`` and ``trace/`` (the edge nodes' timing
marks, unless ``RunSpec.trace`` is off).

This module only orchestrates processes (through paced5g_sim.mission.flight); no ROS import
(paced5g_msgs.trace is plain Python), so it runs from any Python of the sourced workspace.
"""
import functools
import math
import os
import shutil
import socket
import time
import xmlrpc.client
from dataclasses import asdict, dataclass, field

from paced5g_msgs.trace import ENV as TRACE_ENV
from paced5g_sim.mission.flight import Flight, Site
from paced5g_sim.mission.procs import ProcessGroup, free_port, machine_usage, wait_for
from paced5g_sim.topics import TWIST_BODY

OPEN_LAP = 20.0  # [s] "one lap" of a shape that does not repeat (hover, waypoints)


@dataclass
class RunSpec:
    """What one run flies. Names match the launch files' arguments."""

    name: str
    scenario: str = "scenario1"        # paced5g_sim/config/scenarios/<scenario>.yaml
    compensation: bool = True           # False: the paper's "without estimator"
    predictor: str = "rollout"          # rollout | paper
    link_profile: str = "default"       # paced5g_sim/config/link_profiles/<profile>.yaml
    solver: str = ""                    # "" = optimizer.yaml's default
    shape: str = "fast_circle"
    hold: float = 4.0                   # take-off hold before the shape starts [s]
    duration: float = 0.0               # flight time after the loop is live [s]; 0 = hold + one lap + 2 s
    seed: int = 1
    extra_edge_args: dict = field(default_factory=dict)
    extra_onboard_args: dict = field(default_factory=dict)
    # after every field callers pass by position (scripts/mission.py):
    mismatch: str = ""                  # the simulator's truth vs the model: nominal | realistic | stress
                                        # ("" = config/crazyflie.yaml's default)
    disturbance: bool = True            # the edge's disturbance observer (False: d = 0, the paper's model)
    trace: bool = True                  # the edge nodes write timing marks into <run_dir>/trace (PACED5G_TRACE)

    def flight_time(self):
        if self.duration > 0:
            return self.duration
        return self.hold + lap_time(self.shape) + 2.0


def control_config():
    """paced5g_control's shipped configuration, typed (the one reader of its files)."""
    from paced5g_control.config_files import shipped

    return shipped()


def lap_time(shape, config=None):
    """Seconds of one lap of ``shape`` as the shipped trajectory generator flies it
    (2 pi / w of a circle or figure eight; OPEN_LAP for a shape that does not repeat)."""
    from paced5g_control.trajectory import make_shape

    traj = (config or control_config()).trajectory_generator
    w = getattr(make_shape(dict(asdict(traj), shape=shape, hold=0.0)), "w", None)
    return 2.0 * math.pi / w if w else OPEN_LAP


def mismatch_name(name=""):
    """The simulator preset a run flies: ``name``, or config/crazyflie.yaml's default."""
    if name:
        return name
    from paced5g_sim.sim import load_config

    return load_config()[0].mismatch


def _master_online(uri):
    try:
        code, _, _ = xmlrpc.client.ServerProxy(uri).getPid("/paced5g_mission")
        return code == 1
    except OSError:
        return False


def _start_masters(fl, sites, uris, own_edge):
    """roscore per graph (the edge's only if we own it); returns once both answer."""
    for graph in ("edge", "onboard"):
        if graph == "onboard" or own_edge:
            fl.start("roscore_" + graph, sites[graph], ["roscore", "-p", uris[graph].rsplit(":", 1)[1]])
    wait_for(lambda: all(_master_online(u) for u in uris.values()), 30, "the two ROS masters")


@dataclass
class LiveRun:
    """What an event of :func:`run` may act on once the loop is live (the fault benchmark's kills,
    injections and link faults): the processes, the flight, the two masters' URIs, where each
    graph's processes run, and the link emulator's control address (host, port)."""

    group: ProcessGroup
    flight: Flight
    uris: dict
    sites: dict
    link_control: tuple
    log: object = print


def _sites(logs, uris):
    base = dict(os.environ, ROS_IP="127.0.0.1", ROS_LOG_DIR=os.path.join(logs, "ros"), PYTHONUNBUFFERED="1")
    base.pop("ROS_HOSTNAME", None)
    return {"link": Site(base), "edge": Site(dict(base, ROS_MASTER_URI=uris["edge"])),
            "onboard": Site(dict(base, ROS_MASTER_URI=uris["onboard"]))}


def edge_site(site, run_dir, trace=True):
    """The edge launch's site: with ``trace``, its nodes write timing marks (paced5g_msgs.trace) into
    ``<run_dir>/trace`` (emptied first, so a re-run into the same directory is not joined with the
    last one's marks), which the report joins into the exact odometry-to-command latency."""
    env = dict(site.env)
    env.pop(TRACE_ENV, None)
    if trace:
        env[TRACE_ENV] = trace_dir(run_dir)
        shutil.rmtree(env[TRACE_ENV], ignore_errors=True)
        os.makedirs(env[TRACE_ENV])
    return Site(env, site.prefix)


def trace_dir(run_dir):
    """Where a run's edge nodes write their timing marks."""
    return os.path.join(run_dir, "trace")


def run(spec, run_dir, key_file, log=print, live_timeout=60.0, edge_master=None, on_live=None, events=(),
        tolerate=()):
    """Fly one run into ``run_dir``; returns the run.yaml dict. Raises on a failed start.

    ``edge_master``: URI of a running master to use as the edge graph's (a rostest's);
    by default both masters are started here, and the edge's is supervised: when it dies it is
    started again on its port with the same command and environment, and a second edge recorder
    (``edge_restart<n>.bag``) joins the new graph. ``on_live`` is called once the loop is live.
    ``events``: (seconds after the loop went live, callable taking a :class:`LiveRun`) pairs, each
    called once at its time (what it returns goes into run.yaml's ``events``); ``tolerate``:
    processes of the group whose end does not stop the flight (recorded in run.yaml's ``ended``).
    """
    logs = os.path.join(run_dir, "logs")
    uris = {"edge": edge_master or "http://127.0.0.1:%d" % free_port(),
            "onboard": "http://127.0.0.1:%d" % free_port()}
    tunnel_port, link_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM)
    control = ("127.0.0.1", free_port(socket.SOCK_DGRAM))
    sites = _sites(logs, uris)
    nmpc = control_config().nmpc
    meta = {"name": spec.name, "spec": asdict(spec), "edge_master": uris["edge"], "onboard_master": uris["onboard"],
            "r_s": nmpc.r_s, "r_d": nmpc.r_d, "mismatch": mismatch_name(spec.mismatch),
            "odometry_twist": TWIST_BODY}   # how the bags' odometry twist is laid out (report.bags, issue #14)
    with ProcessGroup(logs) as pg:
        fl = Flight(pg, run_dir, spec.name, log)
        _start_masters(fl, sites, uris, own_edge=not edge_master)
        fl.link(sites["link"], spec.link_profile, "127.0.0.1:%d" % link_port, "127.0.0.1:%d" % tunnel_port, spec.seed,
                "%s:%d" % control)
        fl.record(sites["onboard"], "onboard")
        fl.record(sites["edge"], "edge")
        onboard_args = dict({"mismatch": spec.mismatch} if spec.mismatch else {}, **spec.extra_onboard_args)
        fl.onboard(sites["onboard"], spec.scenario, key_file, "127.0.0.1", link_port, onboard_args)
        edge_args = dict(compensation=spec.compensation, predictor=spec.predictor, solver=spec.solver,
                         disturbance=spec.disturbance,
                         shape=spec.shape, hold=spec.hold, key_file=key_file,
                         tunnel_listen="127.0.0.1:%d" % tunnel_port)
        edge_args.update(spec.extra_edge_args)
        fl.edge(edge_site(sites["edge"], run_dir, spec.trace), edge_args)
        took = fl.wait_live(live_timeout)
        use0, machine0, t_use0 = pg.usage(), machine_usage(), time.monotonic()   # CPU over the same span as its divisor
        log("[%s] loop live after %.1f s; flying %.0f s" % (spec.name, took, spec.flight_time()))
        if on_live:
            on_live()
        live = LiveRun(pg, fl, uris, sites, control, log)
        restarts = []

        def edge_recorder():   # the first recorder knows only the dead master: one more for the new graph
            restarts.append(1)
            fl.record(sites["edge"], "edge", "_restart%d" % len(restarts))

        fl.fly(spec.flight_time(), events=[(at, functools.partial(fn, live)) for at, fn in events],
               supervised=None if edge_master else {"roscore_edge": edge_recorder}, tolerate=tolerate)
        span = time.monotonic() - t_use0
        meta["resources"] = _resources(use0, pg.usage(), span)
        meta["machine"] = _machine(machine0, machine_usage(), span)
        fl.close_bags()
    return fl.write_run(meta)  # after the link emulator's exit: its final counters


def _resources(before, after, seconds):
    """Per process over the flight: CPU as % of one core, and peak RSS (since its start)."""
    rows = []
    for name in sorted(after):
        cpu = after[name][0] - before.get(name, (0.0, 0.0))[0]
        rows.append({"process": name, "cpu_percent": round(100.0 * cpu / max(seconds, 1e-9), 1),
                     "rss_peak_mib": round(after[name][1], 1)})
    return rows


def _machine(before, after, seconds):
    """The whole machine over the flight, % of one core: busy (every process, this run's and
    anyone else's) and steal (the hypervisor's), and its core count; None where unknown."""
    if before is None or after is None or seconds <= 0:
        return None
    return {"cpu_percent": round(100.0 * (after[0] - before[0]) / seconds, 1),
            "steal_percent": round(100.0 * (after[1] - before[1]) / seconds, 1), "cores": os.cpu_count(),
            "load_average": [round(x, 2) for x in os.getloadavg()]}
