"""Notice that the ROS master restarted and leave, so the launcher starts the node anew.

rospy registers a node's topics and services with the master once; a master restarted on the
same port (roscore again, a new master pod) knows none of them and rospy never registers again,
so the node keeps running but is lost to the graph (its existing TCPROS connections go on, new
ones are never made). ``start()``, called right after ``rospy.init_node``, runs a daemon thread
that asks the master every ``period`` seconds (XML-RPC, ``timeout`` per call) who it is
(``getPid``, the ``/run_id`` parameter roscore sets) and whether it knows this node at this
node's URI (``lookupNode``). A master that is merely unreachable is waited for (the graph keeps
flying on its connections meanwhile). Once it answers as another master, or no longer knows the
node, the node (a) restores the parameters it snapshotted at start that the new master lacks
(the launch file's ``rosparam`` values die with the master; the first survivor restores them,
the later ones find nothing missing) and (b) exits with EXIT_CODE: ``rospy.signal_shutdown``,
then ``os._exit`` after ``grace`` seconds. roslaunch (``respawn``) or the kubelet
(restartPolicy Always) then starts it again and it registers with the new master.

Parameters: the mapping ``master_watch`` ({enabled, period, timeout, grace}; see
:class:`WatchParams`; a bare ``master_watch: false`` means enabled false), read by relative name (``/master_watch`` for a node in the root
namespace) because each node's private section is a strictly checked parameter set. Absent:
the defaults (on). ``decide`` and ``missing_params`` are the pure logic; ``Watch`` is the loop.
"""
import atexit
import dataclasses
import os
import sys
import threading
import time
import xmlrpc.client

from paced5g_msgs.params import Params

EXIT_CODE = 75  # EX_TEMPFAIL: "try again"; the launcher's restart is the retry
CALLER_ID = "/paced5g_master_watch"
NOT_RESTORED = ("/run_id",)  # the new master's own identity, never the old one's

# decide() verdicts
OK = "ok"                    # the master knows this node here
UNREACHABLE = "unreachable"  # no answer: wait (the node flies on its existing connections)
REGISTERING = "registering"  # not known yet, never was: rospy's first registration is under way
RESTARTED = "restarted"      # another master, or one that lost this node: restore and leave


@dataclasses.dataclass
class WatchParams(Params):
    """The ``master_watch`` section (all times in seconds)."""

    SECTION = "master_watch"
    enabled: bool = True
    period: float = 0.5   # between two looks at the master
    timeout: float = 0.4  # per XML-RPC call; below period, so a hung master cannot stall the watch
    grace: float = 1.0    # after signal_shutdown, before os._exit

    def check(self):
        if not (self.period > 0 and self.timeout > 0 and self.grace >= 0):
            raise ValueError("master_watch: period and timeout must be > 0, grace >= 0, got %r" % (self,))


def params_from(value):
    """WatchParams from the ``master_watch`` parameter: a mapping, or a bare bool for ``enabled``."""
    return WatchParams.from_dict({"enabled": value} if isinstance(value, bool) else value)


@dataclasses.dataclass(frozen=True)
class Observation:
    """One look at the master: did it answer, who is it, where does it have this node."""

    reachable: bool
    run_id: object = None          # its /run_id parameter, None if unset
    pid: object = None             # its getPid
    registered_uri: object = None  # lookupNode(this node), None if unknown


@dataclasses.dataclass(frozen=True)
class WatchState:
    """What the watch knows of the master it started with."""

    run_id: object = None
    pid: object = None
    seen: bool = False   # the master has known this node at its URI at least once
    lost: bool = False   # sticky: once RESTARTED, always RESTARTED


def _differs(a, b):
    return a is not None and b is not None and a != b


def decide(state, obs, own_uri):
    """(new state, verdict) for one observation; pure. Another master (a /run_id or pid other
    than the first one seen), or the master no longer knowing this node at ``own_uri`` after it
    once did, is RESTARTED for good. Unknown before the first registration is REGISTERING."""
    if state.lost:
        return state, RESTARTED
    if not obs.reachable:
        return state, UNREACHABLE
    if _differs(state.run_id, obs.run_id) or _differs(state.pid, obs.pid):
        return dataclasses.replace(state, lost=True), RESTARTED
    state = dataclasses.replace(state, run_id=state.run_id if state.run_id is not None else obs.run_id,
                                pid=state.pid if state.pid is not None else obs.pid)
    if obs.registered_uri == own_uri:
        return dataclasses.replace(state, seen=True), OK
    if state.seen or obs.registered_uri is not None:  # forgotten, or our name at another URI
        return dataclasses.replace(state, lost=True), RESTARTED
    return state, REGISTERING


def missing_params(snapshot, current, prefix="/", skip=NOT_RESTORED):
    """[(key, value)] of the largest subtrees of ``snapshot`` (a rospy.get_param("/") tree) that
    ``current`` lacks; a key ``current`` holds in any form is left alone (never overwritten).
    Pure; the keys in ``skip`` are never restored."""
    out = []
    for k in sorted(snapshot):
        key = prefix + k
        if key in skip:
            continue
        if not isinstance(current, dict) or k not in current:
            out.append((key, snapshot[k]))
        elif isinstance(snapshot[k], dict) and isinstance(current[k], dict):
            out.extend(missing_params(snapshot[k], current[k], key + "/", skip))
    return out


class _TimeoutTransport(xmlrpc.client.Transport):
    def __init__(self, timeout):
        super().__init__()
        self._timeout = timeout

    def make_connection(self, host):
        conn = super().make_connection(host)
        conn.timeout = self._timeout
        return conn


class Master:
    """The few master calls the watch makes, each with a timeout (rospy's own proxy has none)."""

    def __init__(self, uri, timeout):
        self._proxy = xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport(timeout), allow_none=True)

    def _value(self, method, *args):
        """The call's value, None when the master answers code != 1; OSError/xmlrpc errors propagate."""
        code, _msg, value = getattr(self._proxy, method)(CALLER_ID, *args)
        return value if code == 1 else None

    def observe(self, name):
        try:
            pid = self._value("getPid")
            run_id = self._value("getParam", "/run_id")
            uri = self._value("lookupNode", name)
        except (OSError, xmlrpc.client.Error):
            return Observation(False)
        return Observation(pid is not None, run_id, pid, uri)

    def params(self):
        return self._value("getParam", "/")

    def set_param(self, key, value):
        self._value("setParam", key, value)


class Watch:
    """The loop: observe, decide, on RESTARTED restore then leave. ``leave`` never returns in a
    node (it exits the process); a test passes its own."""

    def __init__(self, master, name, own_uri, snapshot, cfg, leave, is_shutdown=lambda: False,
                 log=lambda msg: print(msg, file=sys.stderr)):
        self.master, self.name, self.own_uri, self.snapshot = master, name, own_uri, snapshot
        self.cfg, self.leave, self.is_shutdown, self.log = cfg, leave, is_shutdown, log
        self.state = WatchState(run_id=snapshot.get("run_id") if isinstance(snapshot, dict) else None)
        self.verdict = None
        self.restored = None  # the keys restored, once done

    def step(self):
        """One look; returns the verdict (RESTARTED only once the parameters are restored)."""
        obs = self.master.observe(self.name)
        if self.is_shutdown():  # a node shutting down unregisters: that is not a lost master
            return None
        self.state, verdict = decide(self.state, obs, self.own_uri)
        if verdict == UNREACHABLE and self.verdict != UNREACHABLE:
            self.log("master_watch %s: the master does not answer; waiting for it" % self.name)
        elif verdict == OK and self.verdict == UNREACHABLE:
            self.log("master_watch %s: the master answers again and still knows this node" % self.name)
        self.verdict = verdict
        if verdict == RESTARTED and self.restored is None:
            try:
                self.restored = self._restore()
            except (OSError, xmlrpc.client.Error) as e:  # gone again: the next look retries
                self.log("master_watch %s: restoring the parameters failed (%s), retrying" % (self.name, e))
                return UNREACHABLE
        return verdict

    def _restore(self):
        missing = missing_params(self.snapshot, self.master.params() or {})
        for key, value in missing:
            self.master.set_param(key, value)
        return [k for k, _ in missing]

    def run(self):
        while True:
            verdict = self.step()
            if verdict is None:  # the node is shutting down
                return
            if verdict == RESTARTED:
                self.log("master_watch %s: the master at its URI restarted and does not know this node; restored "
                         "%d parameter subtree(s) it lacked (%s); exiting %d so the launcher starts the node anew"
                         % (self.name, len(self.restored), ", ".join(self.restored) or "none", EXIT_CODE))
                self.leave()
                return
            time.sleep(self.cfg.period)


def _exit_process(grace, shutdown):
    """signal_shutdown, then os._exit(EXIT_CODE) after ``grace`` s, or earlier when the main
    thread ends first (atexit), so the exit status is EXIT_CODE either way."""
    def hard_exit():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(EXIT_CODE)

    atexit.register(hard_exit)  # runs before rospy's own atexit hook (LIFO)
    shutdown("master_watch: the ROS master restarted")
    time.sleep(grace)
    hard_exit()


def start():
    """Start the watch in a daemon thread for the rospy node of this process (call right after
    rospy.init_node). Returns the Watch, or None when ``master_watch/enabled`` is false. A bad
    ``master_watch`` mapping is a clear error here (ValueError), before the node does anything."""
    import rosgraph  # only a node calls this; the module's logic stays ROS-free
    import rospy

    cfg = params_from(rospy.get_param("master_watch", None))
    if not cfg.enabled:
        rospy.loginfo("master_watch: disabled (master_watch/enabled false)")
        return None
    watch = Watch(Master(rosgraph.get_master_uri(), cfg.timeout), rospy.get_name(), rospy.get_node_uri(),
                  rospy.get_param("/"), cfg, lambda: _exit_process(cfg.grace, rospy.signal_shutdown),
                  rospy.is_shutdown, rospy.logwarn)
    threading.Thread(target=watch.run, name="master_watch", daemon=True).start()
    return watch
