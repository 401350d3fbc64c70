"""The mpc's optimizer connection against a real roscore and a stand-in optimizer that freezes
(SIGSTOP: its TCP connections stay open, nothing answers), is killed and is started again.

optimizer_peers.py holds both ends; each runs in its own process on loopback, every process is
stopped by the test. What must hold: no call blocks the step loop (every step returns within
a bound far below a hang), the frozen optimizer's calls are abandoned (not "busy" for ever), and
the restarted optimizer is used from the first step after its service is registered again.
"""
import json
import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import xmlrpc.client

import pytest

pytest.importorskip("rospy")
pytest.importorskip("paced5g_msgs.srv")
if shutil.which("roscore") is None:
    pytest.skip("roscore is not on PATH", allow_module_level=True)

PEERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "optimizer_peers.py")
WAIT = 60.0          # bound on waiting for an event (reached only when the code is wrong)
HANG = 0.5           # a step's call that takes this long would block the 30 Hz loop: a hang


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A process in its own group, its stdout lines on a queue."""

    def __init__(self, argv, env, log):
        self.log = open(log, "w")
        self.p = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=self.log, text=True,
                                  start_new_session=True)
        self.lines = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.put(line.strip())

    def next_line(self, what):
        try:
            return self.lines.get(timeout=WAIT)
        except queue.Empty:
            pytest.fail("no %s within %.0f s" % (what, WAIT))

    def signal(self, sig):
        os.killpg(self.p.pid, sig)

    def stop(self):
        if self.p.poll() is None:
            for sig, grace in ((signal.SIGINT, 10.0), (signal.SIGKILL, 10.0)):
                try:
                    os.killpg(self.p.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self.p.wait(grace)
                    break
                except subprocess.TimeoutExpired:
                    continue
        self.log.close()


@pytest.fixture
def ros(tmp_path):
    port = _free_port()
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port, ROS_IP="127.0.0.1",
               ROS_HOME=str(tmp_path / "ros"), PYTHONUNBUFFERED="1")
    env.pop("ROS_HOSTNAME", None)   # rosgraph prefers it to ROS_IP: a user's unresolvable name must not count
    procs = []

    def start(name, argv):
        p = Proc(argv, env, str(tmp_path / (name + ".log")))
        procs.append(p)
        return p

    master = start("roscore", ["roscore", "-p", str(port)])
    end = time.monotonic() + WAIT
    while True:
        try:
            xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"]).getSystemState("/test")
            break
        except OSError:
            assert master.p.poll() is None and time.monotonic() < end, "roscore did not come up"
            time.sleep(0.1)
    yield start
    for p in reversed(procs):
        p.stop()


def _steps(client, until):
    """The client's step records up to the first for which ``until`` holds (included)."""
    out = []
    while True:
        rec = json.loads(client.next_line("client step"))
        out.append(rec)
        if until(rec):
            return out


def test_a_frozen_then_restarted_optimizer_never_blocks_the_mpc_and_is_reused_at_once(ros):
    client = ros("client", [sys.executable, PEERS, "client"])     # the mpc first: it waits for the service
    stub = ros("stub_1", [sys.executable, PEERS, "stub"])
    registered = float(stub.next_line("registration").split()[1])
    ready = client.next_line("client ready")
    assert ready.startswith("ready"), ready
    print("start-up: calling %.3f s after the optimizer registered" % (float(ready.split()[1]) - registered))
    first = _steps(client, lambda r: True)[0]
    assert first["status"] == "ok" and first["solved"], "the first call after the wait is answered"
    ok = _steps(client, lambda r: r["status"] == "ok" and r["t"] > first["t"] + 0.3)

    stub.signal(signal.SIGSTOP)                                   # frozen mid-flight: connections stay open
    frozen = _steps(client, lambda r: r["abandoned"])
    frozen += _steps(client, lambda r: r["abandoned"])            # a fresh connection hangs too: abandoned again
    assert max(r["dt"] for r in ok + frozen) < HANG, "a step's call blocked the loop"
    statuses = {r["status"] for r in frozen}
    assert "busy" in statuses and "ok" not in statuses
    stub.signal(signal.SIGKILL)
    stub.p.wait(WAIT)

    dead = _steps(client, lambda r: r["status"] == "error")       # a dead optimizer: calls fail at once
    stub2 = ros("stub_2", [sys.executable, PEERS, "stub"])
    registered = float(stub2.next_line("registration").split()[1])
    back = _steps(client, lambda r: r["status"] == "ok" and r["t"] > registered)
    after = [r for r in back if r["t"] > registered]
    assert len(after) <= 2, "the restarted optimizer was reused only after %d steps: %s" % (len(after), after)
    assert max(r["dt"] for r in dead + back) < HANG
    print("restart: %d step(s) after the registration, first answer %.3f s after it"
          % (len(after), after[-1]["t"] + after[-1]["dt"] - registered))
