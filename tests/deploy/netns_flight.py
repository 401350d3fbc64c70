"""The closed-loop flight through the pods, scored like the integration test:
drone <-> link emulator (its own namespace) <-> the tunnel Service's endpoint <-> the pods.

The flight is the mission runner's (paced5g_sim.mission.flight): the same link emulator,
recorders (topics of paced5g_sim.topics), onboard side (onboard.launch), live check and flight
loop, only placed in namespaces: the link in its own, the edge recorder in the master pod (as
`kubectl exec` would), the drone's master, onboard side and recorder in the drone's. The pods
are the edge. The run directory is then scored with the report's metric functions.
"""
import json
import os
import subprocess
import sys

import manifests as m
from kubelet import tail
from netns import DRONE_IP, LINK_DRONE_IP, HarnessError, exec_prefix

from paced5g_sim.mission import procs
from paced5g_sim.mission.flight import Flight, Site

HERE = os.path.dirname(os.path.abspath(__file__))
ENTRYPOINT = os.path.join(m.ROOT, "docker", "ros_entrypoint.sh")
PROBE = os.path.join(m.ROOT, "docker", "paced5g_probe.py")
LINK_LISTEN_PORT = 47100
FLIGHT_NEEDS = ["paced5g_control/mpc", "paced5g_control/optimizer", "paced5g_tunnel/udp_tunnel",
                "paced5g_sim/crazyflie_sim", "paced5g_sim/link_emulator"]
# Euclidean tracking RMS of scenario 1 with the estimator on: the one-machine integration test's bound
# (paced5g_control/test/rostest/check_control.py asserts the same 5 cm).
TRACKING_RMS_BOUND = 0.05  # [m]


class NotReady(Exception):
    """A step needs parts of the project that do not exist yet (the message lists them)."""


def flight_missing(devel, objs):
    """What the closed-loop flight still needs from the project (empty when it can fly)."""
    missing = [x for x in FLIGHT_NEEDS if not os.access(os.path.join(devel, "lib", x), os.X_OK)]
    data = next(iter(m.of_kind(objs, "ConfigMap")))["data"]
    for d in m.of_kind(objs, "Deployment"):
        inv = m.pod_invocation(m.main_container(d))
        missing += [os.path.basename(p) for p in (inv[0] if inv else []) if os.path.basename(p) not in data]
    if not os.path.exists(os.path.join(m.ROOT, "src", "paced5g_sim", "launch", "onboard.launch")):
        missing.append("paced5g_sim/launch/onboard.launch")
    return sorted(set(missing))


def _sites(h, link_ns, drone_ns):
    """Where the flight's processes run: the link's and the drone's namespace, the master pod."""
    master = h.master_pod()
    drone_env = dict(h.image_env, ROS_MASTER_URI="http://%s:11311" % DRONE_IP, ROS_IP=DRONE_IP,
                     ROS_HOME=os.path.join(h.workdir, "drone", "ros"))
    return {"link": Site(h.image_env, tuple(exec_prefix(link_ns) + [ENTRYPOINT])),
            "edge": Site(master.exec_env(), tuple(master.exec_argv(["/ros_entrypoint.sh"]))),
            "drone": Site(drone_env, tuple(exec_prefix(drone_ns) + [ENTRYPOINT])),
            # the drone's own software (its master, onboard.launch): the checkout's, or an image's
            "onboard": h.onboard_site(drone_ns, drone_env)}


def _drone_key(h):
    """The drone's copy of the tunnel key (the Secret's)."""
    key_file = os.path.join(h.workdir, "drone-tunnel.key")
    with open(key_file, "wb") as f:
        f.write(h.secrets["paced5g-tunnel-key"]["tunnel.key"])
    os.chmod(key_file, 0o600)
    return key_file


def _start_drone_master(fl, site, tools):
    fl.start("drone_master", site, ["roscore", "-p", "11311"])
    probe = subprocess.run(tools.argv([sys.executable, PROBE, "master", "--wait", "30"]), env=tools.env,
                           capture_output=True, text=True, timeout=60)
    if probe.returncode != 0:
        raise HarnessError("onboard master: %s" % probe.stderr)


def fly_scenario1(h, report, flight_s=25.0, settle_s=5.0, profile="default"):
    """Fly scenario 1 with the estimator through the pods into ``<workdir>/run``, scores into
    ``report``. Raises NotReady listing what is missing until every part exists."""
    missing = flight_missing(h.devel, h.objs)
    if missing:
        raise NotReady("the closed-loop flight needs: %s" % ", ".join(missing))
    run_dir = os.path.join(h.workdir, "run")
    link_ns, drone_ns = h.add_link_and_drone()
    key_file = _drone_key(h)
    tip, tport = h.tunnel_endpoint()
    sites = _sites(h, link_ns, drone_ns)
    with procs.ProcessGroup(os.path.join(h.workdir, "flight")) as pg:
        fl = Flight(pg, run_dir, "netns-scenario1")
        # The relay binds its edge-side socket to the --listen host: with 0.0.0.0 the kernel gives
        # edge-bound datagrams the link's pod-network address, which the tunnel pod can answer.
        fl.link(sites["link"], profile, "0.0.0.0:%d" % LINK_LISTEN_PORT, "%s:%d" % (tip, tport))
        fl.record(sites["edge"], "edge")
        _start_drone_master(fl, sites["onboard"], sites["drone"])
        fl.onboard(sites["onboard"], "scenario1", key_file, LINK_DRONE_IP, LINK_LISTEN_PORT)
        fl.record(sites["drone"], "onboard")
        fl.wait_live(60.0)
        # an edge command reached the drone (cmd_vel alone may be the onboard tunnel's zero-thrust
        # unlock; cmd_stamped is only ever an edge command)
        report["first_command"] = onboard_echo(sites["drone"], pg, "/cmd_stamped", timeout=30.0)
        fl.fly(flight_s)  # a fixed stretch of simulated mission time
        fl.close_bags()
    fl.write_run({"name": "netns-scenario1", "scenario": 1, "compensation": True, "link_profile": profile,
                  "settle": settle_s})
    score(run_dir, report)


def score(run_dir, report):
    """The integration test's numbers from the recorded run (the report's metric functions)."""
    from paced5g_sim.report import metrics

    run = metrics.load_run(run_dir)      # the bags read once for the four numbers
    rms = metrics.tracking_rms(run)
    est = metrics.estimation_rms(run)
    if rms is None:
        raise HarnessError("no tracking error computable from %s (bags: %s)" % (run_dir, os.listdir(run_dir)))
    report["tracking_rms_euc"] = rms["euc"]
    report["tracking"] = {k: rms[k] for k in ("x", "y", "z", "euc", "n")}
    report["estimation_rms_euc"] = est["euc"] if est else None
    report["delay"] = metrics.delay_summary(run)
    report["command_rate"] = metrics.command_rate(run)
    report["run_dir"] = run_dir


def onboard_echo(site, group, topic, timeout):
    """One message of ``topic`` on the drone's graph (graph_check.py echo), as a dict."""
    res = subprocess.run(site.argv([sys.executable, os.path.join(HERE, "graph_check.py"), "echo", topic,
                                    "--timeout", str(timeout)]),
                         env=site.env, capture_output=True, text=True, timeout=timeout + 30)
    if res.returncode != 0:
        raise HarnessError("no %s on the drone within %.0f s: %s\nonboard: %s\nlink: %s" % (
            topic, timeout, res.stderr[-800:], tail(group.log_path("onboard")), tail(group.log_path("link_emulator"))))
    return json.loads(res.stdout)
