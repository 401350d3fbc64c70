"""One simulated PACED-5G run on one machine: two ROS graphs joined only by the link emulator.

Edge graph (own master): control nodes + edge tunnel endpoint (paced5g_control/edge.launch).
Onboard graph (own master): onboard tunnel endpoint + Crazyflie simulator
(paced5g_sim/onboard.launch). Between them: the link emulator, a plain UDP relay. Each graph
is recorded to its own bag; the run directory then holds everything the report needs:
``edge.bag``, ``onboard.bag``, ``link.json``, ``run.yaml`` and ``logs/``.

This module only orchestrates processes; no ROS import, so it runs from any Python.
"""
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field

import yaml

from paced5g_sim.mission_procs import ProcessGroup, free_port, wait_for

EDGE_TOPICS = ["/reference", "/uav/odometry", "/obstacle/odometry", "/cmd_stamped", "/cmd_old", "/delay",
               "/uav/predicted_state", "/obstacle/predicted_state", "/mpc/diagnostics", "/tunnel/stats"]
ONBOARD_TOPICS = ["/sim/ground_truth", "/uav/odometry", "/obstacle/odometry", "/cmd_vel", "/cmd_stamped",
                  "/tunnel/stats"]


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

    def flight_time(self):
        if self.duration > 0:
            return self.duration
        lap = 2 * 3.141592653589793 * 1.0 / 0.5 if self.shape == "fast_circle" else 20.0
        return self.hold + lap + 2.0


def _launch_args(d):
    return ["%s:=%s" % (k, str(v).lower() if isinstance(v, bool) else v) for k, v in d.items() if v != ""]


def _master_online(uri):
    import xmlrpc.client

    try:
        code, _, _ = xmlrpc.client.ServerProxy(uri).getPid("/paced5g_mission")
        return code == 1
    except OSError:
        return False


def _read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _link_progress(stats):
    """One line from the link emulator's counters (format: paced5g_sim.link_relay)."""
    if not stats:
        return "link: no counters yet"
    parts = []
    for d in ("up", "down"):
        s = stats.get(d) or {}
        parts.append("%s %d pkts %.1f ms" % (d, s.get("delivered", 0), 1e3 * (s.get("delay_mean") or 0.0)))
    return "link: " + ", ".join(parts)


def run(spec, run_dir, key_file, log=print, live_timeout=60.0, edge_master=None, on_live=None):
    """Fly one run into ``run_dir``; returns the run.yaml dict. Raises on a failed start.

    ``edge_master``: URI of a running master to use as the edge graph's (a rostest's);
    by default both masters are started here. ``on_live`` is called once the loop is live.
    """
    os.makedirs(run_dir, exist_ok=True)
    logs = os.path.join(run_dir, "logs")
    edge_uri = edge_master or "http://127.0.0.1:%d" % free_port()
    onboard_uri = "http://127.0.0.1:%d" % free_port()
    tunnel_port, link_port = free_port(2), free_port(2)  # 2 = SOCK_DGRAM
    base_env = dict(os.environ, ROS_IP="127.0.0.1", ROS_LOG_DIR=os.path.join(logs, "ros"), PYTHONUNBUFFERED="1")
    base_env.pop("ROS_HOSTNAME", None)
    edge_env = dict(base_env, ROS_MASTER_URI=edge_uri)
    onboard_env = dict(base_env, ROS_MASTER_URI=onboard_uri)
    link_stats = os.path.join(run_dir, "link.json")
    if os.path.exists(link_stats):
        os.remove(link_stats)

    nmpc = _config("paced5g_control", "optimizer.yaml").get("nmpc", {})
    meta = {"name": spec.name, "spec": asdict(spec), "edge_master": edge_uri, "onboard_master": onboard_uri,
            "r_s": nmpc.get("r_s"), "r_d": nmpc.get("r_d")}
    with ProcessGroup(logs) as pg:
        if not edge_master:
            pg.start("roscore_edge", ["roscore", "-p", edge_uri.rsplit(":", 1)[1]], edge_env)
        pg.start("roscore_onboard", ["roscore", "-p", onboard_uri.rsplit(":", 1)[1]], onboard_env)
        wait_for(lambda: _master_online(edge_uri) and _master_online(onboard_uri), 30, "the two ROS masters")
        pg.start("link_emulator", [sys.executable, _node("paced5g_sim", "link_emulator"),
                                   "--profile", spec.link_profile, "--listen", "127.0.0.1:%d" % link_port,
                                   "--edge", "127.0.0.1:%d" % tunnel_port, "--seed", str(spec.seed),
                                   "--stats-file", link_stats, "--stats-period", "0.5"], base_env)
        edge_args = dict(compensation=spec.compensation, predictor=spec.predictor, solver=spec.solver,
                         shape=spec.shape, hold=spec.hold, key_file=key_file,
                         tunnel_listen="127.0.0.1:%d" % tunnel_port)
        edge_args.update(spec.extra_edge_args)
        onboard_args = dict(driver="sim", scenario=spec.scenario, key_file=key_file,
                            edge_host="127.0.0.1", edge_port=link_port)
        onboard_args.update(spec.extra_onboard_args)
        pg.start("rosbag_onboard", ["rosbag", "record", "-O", os.path.join(run_dir, "onboard.bag"),
                                    "--tcpnodelay"] + ONBOARD_TOPICS, onboard_env)
        pg.start("rosbag_edge", ["rosbag", "record", "-O", os.path.join(run_dir, "edge.bag"),
                                 "--tcpnodelay"] + EDGE_TOPICS, edge_env)
        pg.start("onboard", ["roslaunch", "--wait", "paced5g_sim", "onboard.launch"] + _launch_args(onboard_args),
                 onboard_env)
        pg.start("edge", ["roslaunch", "--wait", "paced5g_control", "edge.launch"] + _launch_args(edge_args),
                 edge_env)

        seen = []  # (time, datagrams delivered down) samples

        def live():
            """Commands flow: the down direction carries >= 20 datagrams/s over a second (the
            tunnel's keepalive replies alone are 2/s), and odometry comes up."""
            dead = pg.dead()
            if dead:
                raise RuntimeError("%s ended during start-up (logs in %s)" % (dead, logs))
            s = _read_json(link_stats) or {}
            up, down = ((s.get(d) or {}).get("delivered", 0) for d in ("up", "down"))
            now = time.monotonic()
            seen.append((now, down))
            old = [c for t, c in seen if now - t >= 1.0]
            return up > 0 and bool(old) and down - old[-1] >= 20

        t0 = time.monotonic()
        wait_for(live, live_timeout, "commands and odometry to cross the link", interval=0.2)
        use0, t_use0 = pg.usage(), time.monotonic()
        log("[%s] loop live after %.1f s; flying %.0f s" % (spec.name, time.monotonic() - t0, spec.flight_time()))
        meta["live_wall_time"] = time.time()
        if on_live:
            on_live()
        end = time.monotonic() + spec.flight_time()
        next_print = 0.0
        while time.monotonic() < end:
            dead = pg.dead()
            if dead:
                raise RuntimeError("%s ended during the flight (logs in %s)" % (dead, logs))
            if time.monotonic() >= next_print:
                left = end - time.monotonic()
                log("[%s] %4.0f s left  %s" % (spec.name, left, _link_progress(_read_json(link_stats))))
                next_print = time.monotonic() + 5.0
            time.sleep(0.2)
        meta["end_wall_time"] = time.time()
        meta["resources"] = _resources(use0, pg.usage(), time.monotonic() - t_use0)
        for name in ("rosbag_edge", "rosbag_onboard"):  # close the bags first, cleanly
            pg.stop(name)
    meta["link"] = _read_json(link_stats)
    with open(os.path.join(run_dir, "run.yaml"), "w") as f:
        yaml.safe_dump(meta, f, sort_keys=False)
    return meta


def _resources(before, after, seconds):
    """Per process over the flight: CPU as % of one core, and peak RSS (since its start)."""
    rows = []
    for name in sorted(after):
        cpu = after[name][0] - before.get(name, (0.0, 0.0))[0]
        rows.append({"process": name, "cpu_percent": round(100.0 * cpu / max(seconds, 1e-9), 1),
                     "rss_peak_mib": round(after[name][1], 1)})
    return rows


def _pkg_dir(pkg):
    """A package's directory in this source tree (the mission runs from the workspace)."""
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, "..", "..", "..", pkg))


def _node(pkg, name):
    return os.path.join(_pkg_dir(pkg), "nodes", name)


def _config(pkg, name):
    with open(os.path.join(_pkg_dir(pkg), "config", name)) as f:
        return yaml.safe_load(f) or {}
