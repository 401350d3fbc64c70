"""How long the edge is without a node after kill -9, and without its graph after a master restart.

A real roscore on a free port, the real ``edge.launch`` (every node respawn="true"), and this
process as the drone's stand-in (100 Hz hover odometry on uav/odometry, an inactive obstacle)
and as the observer. Each node is killed with SIGKILL, ``--runs`` times, one at a time, the
graph settling in between; then the master (rosmaster, by pid) is killed and ``roscore -p PORT``
started again at once, as the mission's supervisor does. Times are from the kill [s]:

  registered  the master has the node at a new URI that answers getPid (the new process)
  serving     its output is back: trajectory_generator a /reference, state_estimator a
              uav/predicted_state, mpc a cmd_stamped, optimizer its service answering the
              connection probe (rospy.wait_for_service), udp_tunnel a tunnel/stats (1 Hz)
  solved      the first cmd_stamped with health OPTIMAL after the kill (after killing the
              optimizer: the mpc asked the new one and got a solve)
  cmd_gap     the longest span without an OPTIMAL cmd_stamped around the kill (what the drone
              misses: beyond failsafe.timeout, 0.25 s, its link-loss failsafe flies)

For the master: ``master`` (the new one answers), ``registered`` (the last of the five at the
new master), ``params`` (the launch file's parameters are all back, restored by the nodes'
master_watch), ``serving`` (the last of the four outputs from a respawned process), ``solved``
(from the respawned mpc and optimizer) and ``cmd_gap``. Prints every run and the medians.
Only processes descending from this run's roscore and roslaunch are ever signalled.

    python src/paced5g_control/bench/bench_respawn.py [--runs 3] [--nodes optimizer,mpc] [--no-master]

Needs a sourced workspace (scripts/env.sh) with a warm solver cache; ~3 min for the defaults.
The observer survives the master restart by registering its own topics again through the
public master and slave APIs (rospy does not; the edge nodes leave and are respawned instead).
"""
import argparse
import os
import platform
import signal
import statistics
import sys
import tempfile
import threading
import time

import rospy
from edge_graph import NODES, Edge, alive, call, ours, wait
from nav_msgs.msg import Odometry

from paced5g_msgs.msg import ControlStamped, PredictedState, ReferenceHorizon, TunnelStats

OUTPUT = {"trajectory_generator": "/reference", "state_estimator": "/uav/predicted_state", "mpc": "/cmd_stamped",
          "udp_tunnel": "/tunnel/stats"}
SUBSCRIBED = {"/reference": ReferenceHorizon, "/uav/predicted_state": PredictedState, "/cmd_stamped": ControlStamped,
              "/tunnel/stats": TunnelStats}
PUBLISHED = {"/uav/odometry": Odometry, "/obstacle/odometry": Odometry}
HEALTH_OPTIMAL = 0


class Observer:
    """This process's rospy node: fake odometry out, arrival times of the edge's outputs in."""

    def __init__(self):
        self.lock = threading.Lock()
        self.arrivals = {t: [] for t in SUBSCRIBED}
        self.optimal = []
        self.hover = None
        for topic, cls in SUBSCRIBED.items():
            rospy.Subscriber(topic, cls, self._cb, callback_args=topic, queue_size=50)
        self.pubs = {t: rospy.Publisher(t, cls, queue_size=1) for t, cls in PUBLISHED.items()}
        threading.Thread(target=self._odometry, daemon=True).start()

    def _cb(self, msg, topic):
        now = time.monotonic()
        with self.lock:
            self.arrivals[topic].append(now)
            if topic == "/reference" and self.hover is None and msg.points:
                self.hover = msg.points[0].position
            if topic == "/cmd_stamped" and getattr(msg, "health", HEALTH_OPTIMAL) == HEALTH_OPTIMAL:
                self.optimal.append(now)

    def _odometry(self):
        while not rospy.is_shutdown():
            try:
                self._publish_odometry()
            except rospy.ROSException:  # closed at shutdown
                return
            time.sleep(0.01)

    def _publish_odometry(self):
        stamp = rospy.Time.now()
        uav, ball = Odometry(), Odometry()
        for m, child in ((uav, "uav"), (ball, "obstacle")):
            m.header.stamp, m.header.frame_id, m.child_frame_id = stamp, "world", child
            m.pose.pose.orientation.w = 1.0
        if self.hover is not None:
            uav.pose.pose.position = self.hover
        ball.pose.pose.position.z = -5.0
        ball.pose.covariance = [-1.0] + [0.0] * 35  # inactive (docs/interfaces.md)
        self.pubs["/uav/odometry"].publish(uav)
        self.pubs["/obstacle/odometry"].publish(ball)

    def longest_gap(self, start, end):
        """[s] the longest span in [start, end] without an OPTIMAL command."""
        with self.lock:
            times = [start] + [a for a in self.optimal if start < a < end] + [end]
        return max(b - a for a, b in zip(times, times[1:]))

    def first_after(self, topic, t, optimal=False):
        with self.lock:
            times = self.optimal if optimal else self.arrivals[topic]
            later = [a for a in times if a > t]
        return later[0] if later else None

    def register_again(self, master):
        """Tell a restarted master about this node's topics (registerPublisher/Subscriber) and
        hand the publishers it lists to our own slave API (publisherUpdate), as rospy would not."""
        me = rospy.get_node_uri()
        for topic, cls in PUBLISHED.items():
            if call(master, "registerPublisher", topic, cls._type, me) is None:
                return False
        for topic, cls in SUBSCRIBED.items():
            pubs = call(master, "registerSubscriber", topic, cls._type, me)
            if pubs is None:
                return False
            call(me, "publisherUpdate", topic, pubs)
        return True


def leaves(tree, prefix=""):
    out = {}
    for k, v in tree.items():
        key = prefix + "/" + k
        if isinstance(v, dict) and v:
            out.update(leaves(v, key))
        else:
            out[key] = v
    return out


def launch_params(tree):
    """The launch file's parameters: everything but the master's own (run_id, roslaunch URIs)."""
    return {k: v for k, v in leaves(tree).items() if k != "/run_id" and not k.startswith("/roslaunch/")}


def steady(edge, obs, timeout=120.0):
    """Every node registered and every output flowing (an OPTIMAL command within the last 0.5 s)."""
    def ok():
        now = time.monotonic()
        return (all(edge.node(n)[1] for n in NODES) and
                all(obs.first_after(t, now - 1.5) for t in OUTPUT.values()) and
                obs.first_after(None, now - 0.5, optimal=True) is not None)
    if wait(ok, timeout, 0.1) is None:
        now = time.monotonic()
        raise RuntimeError("the edge is not steady: unregistered %s, silent %s, OPTIMAL commands %s" % (
            [n for n in NODES if not edge.node(n)[1]], [t for t in OUTPUT.values() if not obs.first_after(t, now - 1.5)],
            obs.first_after(None, now - 0.5, optimal=True) is not None))


def kill_node(edge, obs, name, timeout):
    uri, pid = edge.node(name)
    t0 = time.monotonic()
    os.kill(ours(pid, edge.launch), signal.SIGKILL)
    wait(lambda: not alive(pid), 5)
    res = {"registered": wait(lambda: edge.node(name)[0] not in (None, uri), timeout)}
    if name == "optimizer":
        got = wait(lambda: _service_answers("/optimizer/solve"), timeout)
    else:
        got = wait(lambda: obs.first_after(OUTPUT[name], t0 + 0.05), timeout)
        got = got and obs.first_after(OUTPUT[name], t0 + 0.05)
    res["serving"] = got
    got = wait(lambda: obs.first_after(None, t0 + 0.05, optimal=True), timeout)
    res["solved"] = got and obs.first_after(None, t0 + 0.05, optimal=True)
    time.sleep(1.0)  # let a later hiccup show in the gap
    out = {k: (None if v is None else v - t0) for k, v in res.items()}
    out["cmd_gap"] = obs.longest_gap(t0 - 0.5, time.monotonic())
    return out


def _service_answers(name):
    try:
        rospy.wait_for_service(name, timeout=0.2)
        return True
    except rospy.ROSException:
        return False


def first_times(conds, timeout, interval=0.02):
    """{name: monotonic time cond() first held}, polling every condition not yet met; a
    condition may read the times found so far (its argument)."""
    found, t0 = {}, time.monotonic()
    while len(found) < len(conds) and time.monotonic() - t0 < timeout:
        for name, cond in conds.items():
            if name not in found and cond(found):
                found[name] = time.monotonic()
        time.sleep(interval)
    return found


def restart_master(edge, obs, timeout):
    """kill -9 rosmaster, roscore -p PORT at once; times until the new processes serve."""
    before = {n: edge.node(n) for n in NODES}
    expected = launch_params(edge.params())
    master_pid = call(edge.master, "getPid")
    t0 = time.monotonic()
    os.kill(ours(master_pid, edge.core), signal.SIGKILL)
    edge.core.wait(timeout=30)  # roscore ends with its master (and takes rosout with it)
    edge.start_core()
    conds = {"master": lambda f: True, "observer": lambda f: obs.register_again(edge.master),
             "params": lambda f: all(launch_params(edge.params()).get(k) == v for k, v in expected.items())}
    conds.update({n: (lambda f, n=n: edge.node(n)[0] not in (None, before[n][0])) for n in NODES})
    # an output counts once the process that makes it is the new one (the old ones fly on their
    # connections until their watch makes them leave)
    conds.update({OUTPUT[n]: (lambda f, n=n: n in f and obs.first_after(OUTPUT[n], f[n])) for n in OUTPUT})
    conds["solved"] = lambda f: ("mpc" in f and "optimizer" in f and
                                 obs.first_after(None, max(f["mpc"], f["optimizer"]), optimal=True))
    found = first_times(conds, timeout)
    if "observer" not in found:
        raise RuntimeError("the observer could not register with the new master")
    late = lambda keys: max(found[k] for k in keys) if all(k in found for k in keys) else None  # noqa: E731
    res = {"master": found["master"], "registered": late(NODES), "params": found.get("params"),
           "serving": late(OUTPUT.values()), "solved": found.get("solved")}
    if res["solved"]:
        res["solved"] = obs.first_after(None, max(found["mpc"], found["optimizer"]), optimal=True)
    out = {k: (None if v is None else v - t0) for k, v in res.items()}
    out["cmd_gap"] = obs.longest_gap(t0 - 0.5, (res["solved"] or time.monotonic()) + 1.0)
    out["launch_alive"] = edge.launch.poll() is None
    out["respawned"] = sorted(n for n in NODES if edge.node(n)[1] not in (None, before[n][1]))
    return out


def _fmt(v):
    return "  n/a " if v is None else ("%6s" % v if isinstance(v, bool) else "%6.2f" % v)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--nodes", default=",".join(NODES))
    ap.add_argument("--no-master", action="store_true", help="skip the master restarts")
    ap.add_argument("--timeout", type=float, default=60.0, help="per recovery [s]")
    ap.add_argument("--settle", type=float, default=3.0, help="after a recovery, before the next kill [s]")
    args = ap.parse_args(argv)
    names = [n for n in args.nodes.split(",") if n]
    print("# bench_respawn: %s, load average %s, %d CPUs" % (
        platform.node(), " ".join("%.2f" % a for a in os.getloadavg()), os.cpu_count()), flush=True)
    results = {}
    with tempfile.TemporaryDirectory(prefix="bench_respawn_") as work:
        edge = Edge(work)
        os.environ.update(ROS_MASTER_URI=edge.master, ROS_IP="127.0.0.1")   # for this process's rospy
        try:
            edge.start_core()
            rospy.init_node("respawn_bench", disable_signals=True)
            obs = Observer()
            edge.start_launch()
            steady(edge, obs)
            plan = [(n, kill_node) for n in names] + ([] if args.no_master else [("master", restart_master)])
            for run in range(args.runs):
                for name, fn in plan:
                    r = fn(edge, obs, name, args.timeout) if fn is kill_node else fn(edge, obs, args.timeout)
                    results.setdefault(name, []).append(r)
                    print("run %d %-20s %s" % (run + 1, name, "  ".join("%s %s" % (k, _fmt(v) if not isinstance(v, list)
                                                                              else ",".join(v)) for k, v in r.items())),
                          flush=True)
                    time.sleep(args.settle)
                    steady(edge, obs)
        except Exception:
            with open(os.path.join(work, "edge.log"), errors="replace") as f:
                sys.stderr.write("# edge.log, last lines:\n" + "".join(f.readlines()[-30:]))
            raise
        finally:
            rospy.signal_shutdown("done")
            edge.close()
    print("# medians over %d runs [s from the kill]" % args.runs)
    for name, runs in results.items():
        keys = [k for k in runs[0] if not isinstance(runs[0][k], (bool, list))]
        med = {k: statistics.median([r[k] for r in runs if r[k] is not None] or [float("nan")]) for k in keys}
        print("%-20s %s" % (name, "  ".join("%s %.2f" % kv for kv in med.items())), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
