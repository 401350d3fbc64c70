"""The pieces of one flight over the emulated link, shared by the mission runner and the
deployment harness (tests/deploy/netns_flight.py) (ROS-free).

A flight is: the link emulator between the onboard tunnel and the edge's, a recorder per graph
(topics from paced5g_sim.topics), the onboard side (paced5g_sim's onboard.launch), on the one
machine also the edge (paced5g_control's edge.launch), then waiting until commands and
odometry cross the link, flying for a while with the processes watched (and, for the fault
benchmark, events at given times after the loop went live, the deaths of some processes
tolerated and others restarted by a supervisor), and closing the bags.
Where a process runs is a :class:`Site`: its environment and an argv prefix (nothing on the
one machine; ``ip netns exec NS ...`` in the harness). The processes live in a
:class:`~paced5g_sim.mission.procs.ProcessGroup`, which stops them all on exit.
"""
import json
import os
import time
from dataclasses import dataclass

import yaml

from paced5g_sim import topics
from paced5g_sim.mission.procs import wait_for

LIVE_DOWN_RATE = 20  # datagrams/s down the link that mean commands flow (tunnel keepalive replies: 2/s)


@dataclass
class Site:
    """Where a process runs: its environment, and an argv prefix that puts it there."""

    env: dict
    prefix: tuple = ()

    def argv(self, cmd):
        return list(self.prefix) + list(cmd)


def node_path(pkg, exe):
    """A package's executable as ``rosrun`` finds it (catkin's libexec dirs: devel or install lib/)."""
    from catkin.find_in_workspaces import find_in_workspaces

    found = find_in_workspaces(["libexec"], project=pkg, path=exe, first_match_only=True)
    if not found:
        raise FileNotFoundError("no executable %s/%s in the sourced workspaces (source scripts/env.sh)" % (pkg, exe))
    return found[0]


def launch_args(d):
    """roslaunch ``name:=value`` arguments; empty values are left to the launch file's default."""
    return ["%s:=%s" % (k, str(v).lower() if isinstance(v, bool) else v) for k, v in d.items() if v != ""]


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def link_progress(stats):
    """One line from the link emulator's counters (format: paced5g_sim.link_relay)."""
    if not stats:
        return "link: no counters yet"
    parts = []
    for d in ("up", "down"):
        s = stats.get(d) or {}
        parts.append("%s %d pkts %.1f ms" % (d, s.get("delivered", 0), 1e3 * (s.get("delay_mean") or 0.0)))
    return "link: " + ", ".join(parts)


class Flight:
    """One flight's processes in ``group``, its files in ``run_dir`` (bags, link.json)."""

    def __init__(self, group, run_dir, name, log=print):
        self.group, self.run_dir, self.name, self.log = group, run_dir, name, log
        self.stats_file = os.path.join(run_dir, "link.json")
        self.recorders = []
        self.meta = {}  # live_wall_time, end_wall_time once flown; events, restarts, ended if any
        os.makedirs(run_dir, exist_ok=True)
        if os.path.exists(self.stats_file):
            os.remove(self.stats_file)

    def start(self, name, site, cmd):
        return self.group.start(name, site.argv(cmd), site.env)

    # -- the processes
    def link(self, site, profile, listen, edge, seed=1, control=None):
        """The link emulator: relays UDP between ``listen`` (the drone dials it) and ``edge``;
        ``control`` ("host:port"): where it takes faults (paced5g_sim.link_faults)."""
        return self.start("link_emulator", site, [
            node_path("paced5g_sim", "link_emulator"), "--profile", profile, "--listen", listen, "--edge", edge,
            "--seed", str(seed), "--stats-file", self.stats_file, "--stats-period", "0.5"]
            + (["--control", control] if control else []))

    def record(self, site, graph, suffix=""):
        """rosbag of ``graph``'s recorded topics into ``<run_dir>/<graph><suffix>.bag`` (a suffix
        for a second recorder, after the graph's master was restarted)."""
        name = "rosbag_" + graph + suffix
        self.recorders.append(name)
        return self.start(name, site, ["rosbag", "record", "-O", os.path.join(self.run_dir, graph + suffix + ".bag"),
                                       "--tcpnodelay"] + topics.recorded(graph))

    def onboard(self, site, scenario, key_file, edge_host, edge_port, extra=None):
        """The drone's side: onboard tunnel dialling ``edge_host:edge_port`` and the simulator."""
        args = dict(driver="sim", scenario=scenario, key_file=key_file, edge_host=edge_host, edge_port=edge_port)
        args.update(extra or {})
        return self.start("onboard", site, ["roslaunch", "--wait", "paced5g_sim", "onboard.launch"] + launch_args(args))

    def edge(self, site, args):
        """The edge graph on this machine: the control nodes and the edge tunnel (edge.launch)."""
        return self.start("edge", site, ["roslaunch", "--wait", "paced5g_control", "edge.launch"] + launch_args(args))

    # -- the flight
    def check_alive(self, when, tolerate=()):
        """Raise when a process ended; one named in ``tolerate`` is recorded in meta["ended"] once."""
        dead = self.group.dead()
        ended = self.meta.setdefault("ended", []) if tolerate else []
        for name, code in dead:
            if name in tolerate and not any(e["name"] == name for e in ended):
                self.log("[%s] %s ended (exit code %s); flying on" % (self.name, name, code))
                ended.append({"name": name, "returncode": code, "wall_time": time.time()})
        dead = [d for d in dead if d[0] not in tolerate]
        if dead:
            raise RuntimeError("%s ended %s (logs in %s)" % (dead, when, self.group.log_dir))

    def supervise(self, supervised):
        """Restart each process of ``supervised`` (name -> callable run after the restart, or
        None) that died, as a supervisor would; recorded in meta["restarts"]."""
        for name, code in self.group.dead():
            if name in supervised:
                self.log("[%s] %s died (exit code %s): restarting it" % (self.name, name, code))
                self.group.restart(name)
                self.meta.setdefault("restarts", []).append({"name": name, "returncode": code,
                                                             "wall_time": time.time()})
                if supervised[name] is not None:
                    supervised[name]()

    def wait_live(self, timeout):
        """Until commands flow: >= LIVE_DOWN_RATE datagrams/s down over a second and odometry up."""
        seen = []  # (time, datagrams delivered down)

        def live():
            self.check_alive("during start-up")
            s = read_json(self.stats_file) or {}
            up, down = ((s.get(d) or {}).get("delivered", 0) for d in ("up", "down"))
            now = time.monotonic()
            seen.append((now, down))
            old = [c for t, c in seen if now - t >= 1.0]
            return up > 0 and bool(old) and down - old[-1] >= LIVE_DOWN_RATE

        t0 = time.monotonic()
        wait_for(live, timeout, "commands and odometry to cross the link", interval=0.2)
        return time.monotonic() - t0

    def fly(self, seconds, progress_period=5.0, events=(), supervised=None, tolerate=()):
        """``seconds`` of flight with the processes watched and the link's counters logged.

        ``events``: (seconds after the start of the flight, callable) pairs, each called once when
        its time has come (its return value, if any, goes into meta["events"] with the wall time);
        ``supervised``: see :meth:`supervise`; ``tolerate``: processes whose end does not stop the
        flight (see :meth:`check_alive`).
        """
        self.meta["live_wall_time"] = time.time()
        t0 = time.monotonic()
        end = t0 + seconds
        todo = sorted(events, key=lambda e: e[0])
        next_print = 0.0
        while time.monotonic() < end:
            if supervised:
                self.supervise(supervised)
            self.check_alive("during the flight", tolerate)
            while todo and time.monotonic() - t0 >= todo[0][0]:
                at, fn = todo.pop(0)
                wall = time.time()
                out = fn()
                self.meta.setdefault("events", []).append(dict(out or {}, at=at, wall_time=wall))
            if time.monotonic() >= next_print:
                self.log("[%s] %4.0f s left  %s" % (self.name, end - time.monotonic(),
                                                    link_progress(read_json(self.stats_file))))
                next_print = time.monotonic() + progress_period
            wait = min(0.2, todo[0][0] - (time.monotonic() - t0)) if todo else 0.2
            time.sleep(max(0.0, wait))
        self.meta["end_wall_time"] = time.time()

    def close_bags(self):
        """Stop the recorders first, cleanly (SIGINT: rosbag writes its index)."""
        for name in self.recorders:
            self.group.stop(name)
        self.recorders = []

    def write_run(self, meta):
        """``run.yaml``: ``meta``, the flight's wall times and the link's final counters."""
        meta = dict(meta, **self.meta)
        meta["link"] = read_json(self.stats_file)
        with open(os.path.join(self.run_dir, "run.yaml"), "w") as f:
            yaml.safe_dump(meta, f, sort_keys=False)
        return meta
