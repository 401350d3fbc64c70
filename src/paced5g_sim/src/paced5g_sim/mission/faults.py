"""The issue's faults as mission runs: what each row injects and when (ROS-free).

One row is one short simulated flight (scenario 1, estimator on, the realistic simulator
preset, default link): the take-off hold, the fault ``fault_at`` seconds after the loop went
live, ``after`` more seconds of flight. How a row is judged is :mod:`paced5g_sim.mission.fault_eval`;
the benchmark (bench/bench_faults.py) and the fault rostests (test/rostest/check_faults.py) fly
rows through :func:`fly` and judge them with the same code.

Kinds of fault:

- ``kill``: SIGKILL to an edge node's process, found by its ROS name under the edge roslaunch;
- ``master``: SIGKILL to the edge roscore and its children (the runner's supervisor restarts it);
- ``link``: a :class:`paced5g_sim.link_faults.Fault` sent to the link emulator's control address;
- ``inject``: ``nodes/fault_injector`` publishes hostile messages on the edge graph
  (:mod:`paced5g_sim.faults`);
- ``clock``: the drone PC's clock off by ``arg`` seconds from the start (onboard.launch's
  ``clock_offset``); nothing happens at the fault time;
- ``none``: the baseline flight.
"""
import collections
import signal

from paced5g_sim.link_faults import Fault, send_fault
from paced5g_sim.mission.flight import node_path
from paced5g_sim.mission.procs import kill
from paced5g_sim.mission.runner import RunSpec, run

FAULT_AT = 10.0     # [s] after the loop went live
AFTER = 18.0        # [s] flown after the fault
HOLD = 4.0          # [s] take-off hold
# processes whose end must not stop a fault flight (it is what some faults do): the edge launch
# (today the edge tunnel is `required`) and the edge recorders (when the edge master dies)
TOLERATE = ("edge", "rosbag_edge", "rosbag_edge_restart1", "rosbag_edge_restart2")
EDGE_NODES = ("trajectory_generator", "state_estimator", "optimizer", "mpc", "udp_tunnel")

Row = collections.namedtuple("Row", "name doc kind arg")
Row.__doc__ = "One fault: row name, the table's wording, kind (see the module doc) and its argument."


def _link(**kw):
    return Fault.from_dict(kw).to_dict()


ROWS = collections.OrderedDict((r.name, r) for r in [
    Row("baseline", "no fault", "none", None),
    Row("future_odometry", "one odometry stamped 100 s in the future", "inject", "future_odometry"),
    Row("kill_optimizer", "kill optimizer", "kill", "optimizer"),
    Row("kill_state_estimator", "kill state_estimator", "kill", "state_estimator"),
    Row("delay_step", "delay spike ~60 -> ~320 ms closed loop for 3 s", "link",
        _link(kind="delay", extra=0.13, duration=3.0)),
    Row("stall_4s", "link stalled 4 s, then released (a burst)", "link", _link(kind="stall", duration=4.0)),
    Row("future_reference", "one reference stamped 100 s in the future", "inject", "future_reference"),
    Row("kill_trajectory_generator", "kill trajectory_generator", "kill", "trajectory_generator"),
    Row("kill_udp_tunnel", "kill edge udp_tunnel", "kill", "udp_tunnel"),
    Row("kill_mpc", "kill mpc", "kill", "mpc"),
    Row("kill_rosmaster", "kill edge rosmaster", "master", None),
    Row("outage_1s", "link outage 1 s", "link", _link(kind="outage", duration=1.0)),
    Row("outage_4s", "link outage 4 s", "link", _link(kind="outage", duration=4.0)),
    Row("clock_behind_0.2", "onboard clock 0.2 s behind", "clock", -0.2),
    Row("clock_ahead_0.5", "onboard clock 0.5 s ahead", "clock", 0.5),
    Row("clock_behind_0.5", "onboard clock 0.5 s behind", "clock", -0.5),
    Row("far_odometry", "odometry of 1e6 m (40 messages)", "inject", "far_odometry"),
    Row("loss_30", "30 % loss both ways (until the end)", "link",
        _link(kind="loss", duration=AFTER, loss={"model": "bernoulli", "p": 0.3})),
    Row("gilbert_elliott", "Gilbert-Elliott bursts, 10 % in bursts of 5 (until the end)", "link",
        _link(kind="loss", duration=AFTER, loss={"model": "gilbert_elliott", "rate": 0.1, "mean_burst": 5})),
    Row("nan_odometry", "NaN odometry (10 messages)", "inject", "nan_odometry"),
    Row("malformed_reference", "malformed references (3 points, NaN, dt 0, dt < 0, none)", "inject",
        "malformed_reference"),
])


def row(name):
    try:
        return ROWS[name]
    except KeyError:
        raise ValueError("unknown fault %r (%s)" % (name, ", ".join(ROWS))) from None


def duration(r):
    """How long the fault itself lasts [s] (0: an instant; a kill or an injection)."""
    return float(r.arg["duration"]) if r.kind == "link" else 0.0


def judged_as(r):
    """Which targets a row has (paced5g_sim.mission.fault_eval.targets): every kill of an edge
    process (the master too) must recover, a delay step keep its RMS, the rest fly on."""
    if r.kind in ("kill", "master"):
        return "kill"
    if r.kind == "link" and r.arg["kind"] == "delay":
        return "delay"
    return "fly"


def spec(r, hold=HOLD, fault_at=FAULT_AT, after=AFTER, seed=1):
    """The RunSpec of a row: scenario 1, estimator on, realistic preset, default link."""
    extra = {"clock_offset": r.arg} if r.kind == "clock" else {}
    return RunSpec(name=r.name, scenario="scenario1", compensation=True, link_profile="default", hold=hold,
                   duration=fault_at + after, seed=seed, extra_onboard_args=extra, mismatch="realistic")


def apply(r, live):
    """Inject the row's fault into the live run (a :class:`~paced5g_sim.mission.runner.LiveRun`);
    returns what was done, for run.yaml's ``events``."""
    out = {"fault": r.name, "kind": r.kind}
    if r.kind == "kill":
        pids = live.group.node_pids("edge", r.arg)
        if not pids:
            raise RuntimeError("fault %s: no process of node %s under the edge launch" % (r.name, r.arg))
        out["pids"] = kill(pids, signal.SIGKILL)
    elif r.kind == "master":
        out["pids"] = live.group.kill_tree("roscore_edge")
    elif r.kind == "link":
        out["link"] = send_fault(live.link_control, r.arg)
    elif r.kind == "inject":
        site = live.sites["edge"]
        proc = live.group.start("inject_" + r.arg, site.argv([node_path("paced5g_sim", "fault_injector"), r.arg]),
                                site.env, transient=True)
        out["pid"] = proc.pid
    live.log("[%s] fault: %s %s" % (r.name, r.doc, {k: v for k, v in out.items() if k not in ("fault", "kind")}))
    return out


def fly(r, run_dir, key_file, log=print, edge_master=None, hold=HOLD, fault_at=FAULT_AT, after=AFTER, seed=1):
    """Fly one row into ``run_dir``; returns run.yaml's dict (its ``events`` hold the fault's wall time)."""
    if r.kind == "master" and edge_master:
        raise ValueError("fault %s needs the edge master of the run (not a rostest's)" % r.name)
    events = [] if r.kind in ("none", "clock") else [(fault_at, lambda live: apply(r, live))]
    meta = run(spec(r, hold, fault_at, after, seed), run_dir, key_file, log=log, edge_master=edge_master,
               events=events, tolerate=TOLERATE)
    return meta


def fault_wall_time(meta, fault_at=FAULT_AT):
    """When the row's fault happened [s, wall clock]: its event, else (clock, baseline) the time
    it would have come."""
    for e in meta.get("events") or []:
        if "fault" in e:
            return float(e["wall_time"])
    return float(meta["live_wall_time"]) + fault_at
