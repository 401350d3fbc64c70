"""The master watch's decisions and parameter restore, without a master (paced5g_msgs.master_watch)."""
import socket
import xmlrpc.client

import pytest

from paced5g_msgs import master_watch as mw
from paced5g_msgs.master_watch import (
    OK,
    REGISTERING,
    RESTARTED,
    UNREACHABLE,
    Observation,
    Watch,
    WatchParams,
    WatchState,
    decide,
    missing_params,
)

ME = "http://127.0.0.1:40001/"


def _run(observations, state=None, own=ME):
    """Verdicts of a sequence of observations, fed through decide() in order."""
    state = state or WatchState()
    out = []
    for obs in observations:
        state, verdict = decide(state, obs, own)
        out.append(verdict)
    return state, out


def test_same_master_knowing_the_node_is_ok_and_an_outage_is_only_waited_for():
    same = Observation(True, "run-a", 100, ME)
    state, verdicts = _run([same, Observation(False), Observation(False), same])
    assert verdicts == [OK, UNREACHABLE, UNREACHABLE, OK]
    assert state == WatchState("run-a", 100, seen=True, lost=False)


def test_not_yet_registered_is_waited_for_until_rospy_registers():
    state, verdicts = _run([Observation(True, "run-a", 100, None)] * 3 + [Observation(True, "run-a", 100, ME)])
    assert verdicts == [REGISTERING] * 3 + [OK]


@pytest.mark.parametrize("new", [
    Observation(True, "run-b", 100, None),  # roscore again: a new /run_id (the pid may repeat in a container)
    Observation(True, "run-a", 101, None),  # same run_id (a bare rosmaster that got ours restored), new pid
    Observation(True, "run-b", 100, ME),    # a new master the node already touched again (one topic): still lost
    Observation(True, None, None, None),    # no identity at all, but it forgot the node
    Observation(True, "run-a", 100, "http://127.0.0.1:40999/"),  # our name, another process
])
def test_another_master_or_a_forgetful_one_is_a_restart_for_good(new):
    state, verdicts = _run([Observation(True, "run-a", 100, ME), Observation(False), new,
                            Observation(True, "run-a", 100, ME)])
    assert verdicts == [OK, UNREACHABLE, RESTARTED, RESTARTED], "sticky: never OK again"
    assert state.lost


def test_a_restart_before_the_first_registration_is_caught_by_the_snapshot_run_id():
    # the snapshot (taken at start) names run-a; the first look already meets run-b
    _, verdicts = _run([Observation(True, "run-b", 7, None)], WatchState(run_id="run-a"))
    assert verdicts == [RESTARTED]


def test_identity_parts_unknown_at_first_are_adopted_then_compared():
    _, verdicts = _run([Observation(True, None, 100, ME), Observation(True, "late", 100, ME),
                        Observation(True, "other", 100, ME)])
    assert verdicts == [OK, OK, RESTARTED]


def test_missing_params_restores_only_what_the_new_master_lacks():
    snapshot = {"run_id": "old", "rosdistro": "noetic\n",
                "mpc": {"rate": 30.0, "limits": {"tilt": 0.5}},
                "udp_tunnel": {"key_file": "/k", "role": "edge"},
                "nmpc": {"N": 20, "Ts": 0.0333},
                "flag": False}
    current = {"run_id": "new", "rosdistro": "noetic\n",
               "udp_tunnel": {"role": "onboard"},      # present: never overwritten
               "nmpc": 5}                               # present in another form: left alone
    got = missing_params(snapshot, current)
    assert got == [("/flag", False), ("/mpc", {"rate": 30.0, "limits": {"tilt": 0.5}}),
                   ("/udp_tunnel/key_file", "/k")]
    assert missing_params(snapshot, {}) == [(k, v) for k, v in
                                             [("/flag", False), ("/mpc", snapshot["mpc"]), ("/nmpc", snapshot["nmpc"]),
                                              ("/rosdistro", "noetic\n"), ("/udp_tunnel", snapshot["udp_tunnel"])]]
    assert "/run_id" not in dict(missing_params(snapshot, {})), "the new master's identity is its own"
    assert missing_params(snapshot, snapshot) == []


def test_watch_params_defaults_and_checks():
    assert WatchParams.from_dict(None) == WatchParams(enabled=True, period=0.5, timeout=0.4, grace=1.0)
    assert WatchParams.from_dict({"enabled": "false"}).enabled is False
    for bad in ({"period": 0.0}, {"timeout": -1.0}, {"grace": -0.1}, {"perod": 1.0}, {"enabled": 1}, "off", 0):
        with pytest.raises(ValueError, match="master_watch"):
            mw.params_from(bad)
    assert mw.params_from(False) == WatchParams(enabled=False) and mw.params_from(None) == WatchParams()


class FakeMaster:
    """A parameter server and lookupNode table; ``down`` makes every call fail like a dead socket."""

    def __init__(self, run_id, pid, nodes, params):
        self.run_id, self.pid, self.nodes, self.tree = run_id, pid, dict(nodes), params
        self.down = False
        self.fail_set = 0
        self.sets = []

    def observe(self, name):
        return mw.Observation(False) if self.down else Observation(True, self.run_id, self.pid, self.nodes.get(name))

    def params(self):
        if self.down:
            raise ConnectionRefusedError(111, "refused")
        return self.tree

    def set_param(self, key, value):
        if self.fail_set:
            self.fail_set -= 1
            raise xmlrpc.client.Fault(1, "boom")
        self.sets.append(key)
        parts = key.strip("/").split("/")
        d = self.tree
        for p in parts[:-1]:
            d = d.setdefault(p, {})
        d[parts[-1]] = value


def _watch(master, snapshot, shutdown=lambda: False):
    left, logs = [], []
    w = Watch(master, "/mpc", ME, snapshot, WatchParams(), lambda: left.append(True), shutdown, logs.append)
    return w, left, logs


def test_watch_restores_then_reports_restarted_and_a_second_survivor_restores_nothing():
    snapshot = {"run_id": "a", "mpc": {"rate": 30.0}, "nmpc": {"N": 20}}
    master = FakeMaster("a", 10, {"/mpc": ME}, {"run_id": "a", "mpc": {"rate": 30.0}, "nmpc": {"N": 20}})
    w, _, logs = _watch(master, snapshot)
    assert [w.step(), w.step()] == [OK, OK]
    master.down = True
    assert w.step() == UNREACHABLE and "does not answer" in logs[-1]
    # roscore again on the same port: new run_id, same pid by chance, empty tree, nobody known
    master.__init__("b", 10, {}, {"run_id": "b", "rosdistro": "noetic\n"})
    master.fail_set = 1   # the first restore attempt fails: retried at the next look, not skipped
    assert w.step() == UNREACHABLE and w.restored is None and "retrying" in logs[-1]
    assert w.step() == RESTARTED
    assert sorted(w.restored) == ["/mpc", "/nmpc"] and master.tree["mpc"] == {"rate": 30.0}
    assert master.tree["run_id"] == "b"
    w2, _, _ = _watch(master, dict(snapshot))
    w2.state = WatchState("a", 10, seen=True)
    assert w2.step() == RESTARTED and w2.restored == []


def test_run_leaves_once_on_a_restart_and_not_on_a_normal_shutdown():
    master = FakeMaster("a", 10, {"/mpc": ME}, {"run_id": "a"})
    w, left, _ = _watch(master, {"run_id": "a", "x": 1})
    w.cfg = WatchParams(period=0.001)
    w.state = WatchState("a", 10, seen=True)
    master.nodes.clear()  # forgotten (e.g. a master restarted between two looks, same identity unknown)
    w.run()
    assert left == [True] and master.tree["x"] == 1
    # a node shutting down unregisters itself: the watch ends quietly, leave() is never called
    master2 = FakeMaster("a", 10, {}, {"run_id": "a"})
    w, left, _ = _watch(master2, {"run_id": "a"}, shutdown=lambda: True)
    w.state = WatchState("a", 10, seen=True)
    w.run()
    assert left == [] and master2.sets == []


def test_a_master_that_accepts_but_never_answers_is_unreachable_not_a_hang():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)  # the kernel accepts; nobody ever answers
        master = mw.Master("http://127.0.0.1:%d/" % s.getsockname()[1], timeout=0.05)
        assert master.observe("/mpc") == Observation(False)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed: connection refused
    assert mw.Master("http://127.0.0.1:%d/" % port, timeout=0.05).observe("/mpc") == Observation(False)
