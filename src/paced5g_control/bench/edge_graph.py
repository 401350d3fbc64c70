"""One edge graph for a benchmark: a roscore on a free port and the real edge.launch, and their end.

Shared by bench_respawn.py (kills its nodes) and bench_edge.py (N of them side by side). Every
process is started in a session of its own and stopped with its group (SIGINT, then SIGKILL);
roslaunch gives each node a session of its own, so the nodes it started are listed before and
killed after if still alive. Only processes descending from our own Popen objects are ever
signalled (``ours``). The master is spoken to over its XML-RPC API, so the caller needs no rospy.
"""
import os
import signal
import socket
import subprocess
import time
import xmlrpc.client

NODES = ("trajectory_generator", "state_estimator", "mpc", "optimizer", "udp_tunnel")
CALLER = "/edge_bench"


def free_port(kind=socket.SOCK_STREAM):
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(argv, env, log):
    with open(log, "ab") as f:
        return subprocess.Popen(argv, env=env, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)


def stop(proc, timeout=30.0):
    """SIGINT to the group (roslaunch stops its nodes), then SIGKILL."""
    for sig in (signal.SIGINT, signal.SIGKILL):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass


def _stat(pid):
    """The fields of /proc/<pid>/stat after the command name (0 state, 1 ppid, 11 utime, 12 stime)."""
    try:
        with open("/proc/%d/stat" % pid) as f:
            return f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def alive(pid):
    """The process runs (a zombie, killed but not yet reaped by roslaunch, is dead for our purpose)."""
    fields = _stat(pid)
    return bool(fields) and fields[0] != "Z"


def parent(pid):
    fields = _stat(pid)
    try:
        return int(fields[1]) if fields else None
    except (IndexError, ValueError):
        return None


def children(pid):
    """PIDs of the living processes whose parent is ``pid``."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit() and parent(int(entry)) == pid and alive(int(entry)):
            out.append(int(entry))
    return sorted(out)


_TICK = float(os.sysconf("SC_CLK_TCK"))


def cpu_seconds(pid):
    """User + system CPU time [s] of a living process so far, or None."""
    fields = _stat(pid)
    if not fields:
        return None
    return (int(fields[11]) + int(fields[12])) / _TICK


def call(uri, method, *args, timeout=0.5):
    """One ROS XML-RPC call's value, or None (error, refused, code != 1)."""
    class T(xmlrpc.client.Transport):
        def make_connection(self, host):
            c = super().make_connection(host)
            c.timeout = timeout
            return c
    try:
        code, _, value = getattr(xmlrpc.client.ServerProxy(uri, transport=T()), method)(CALLER, *args)
    except (OSError, xmlrpc.client.Error):
        return None
    return value if code == 1 else None


def ours(pid, proc):
    """pid is a child of our Popen ``proc`` (never signal another session's master or node)."""
    if not pid or parent(pid) != proc.pid:
        raise RuntimeError("pid %s is not a child of our %s (pid %d)" % (pid, proc.args[0], proc.pid))
    return pid


def wait(cond, timeout, interval=0.01):
    """The monotonic time cond() was first seen true, polling, or None after timeout."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return time.monotonic()
        time.sleep(interval)
    return None


class Edge:
    """roscore + edge.launch in a scratch directory; the pids and URIs of the nodes.

    ``env``: extra environment of both (e.g. PACED5G_TRACE); ``launch_args``: more
    ``name:=value`` for edge.launch. The tunnel key is written to ``key_path`` and the edge
    tunnel listens on UDP ``127.0.0.1:tunnel_port``.
    """

    def __init__(self, workdir, env=None, launch_args=()):
        self.dir = workdir
        os.makedirs(workdir, exist_ok=True)
        self.port = free_port()
        self.master = "http://127.0.0.1:%d" % self.port
        self.env = dict(os.environ, ROS_MASTER_URI=self.master, ROS_IP="127.0.0.1", ROS_HOME=os.path.join(workdir, "ros"),
                        ROS_LOG_DIR=os.path.join(workdir, "log"), PYTHONUNBUFFERED="1", **(env or {}))
        self.env.pop("ROS_HOSTNAME", None)
        self.key_path = os.path.join(workdir, "tunnel.key")
        with open(os.open(self.key_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w") as f:
            f.write(os.urandom(32).hex() + "\n")
        self.tunnel_port = free_port(socket.SOCK_DGRAM)
        self.core = self.launch = None
        self.launch_argv = ["roslaunch", "paced5g_control", "edge.launch", "key_file:=" + self.key_path,
                            "tunnel_listen:=127.0.0.1:%d" % self.tunnel_port] + list(launch_args)

    def start_core(self):
        self.core = start(["roscore", "-p", str(self.port)], self.env, os.path.join(self.dir, "roscore.log"))
        if wait(lambda: parent(call(self.master, "getPid") or 0) == self.core.pid, 30) is None:
            raise RuntimeError("our roscore did not answer on port %d (taken by another?)" % self.port)

    def start_launch(self):
        self.launch = start(self.launch_argv, self.env, os.path.join(self.dir, "edge.log"))

    def node(self, name):
        """(uri, pid) of /name as the master has it and the node answers, else (None, None)."""
        uri = call(self.master, "lookupNode", "/" + name)
        pid = call(uri, "getPid") if uri else None
        return (uri, pid) if pid else (None, None)

    def params(self):
        return call(self.master, "getParam", "/") or {}

    def processes(self):
        """{label: pid} of what runs this graph now: each node under our roslaunch, the launch
        itself (``roslaunch``) and the master's processes (``roscore``, ``rosmaster``, ``rosout``)."""
        out = {}
        if self.launch is not None:
            for n in NODES:
                pid = self.node(n)[1]
                if pid and parent(pid) == self.launch.pid:
                    out[n] = pid
            out["roslaunch"] = self.launch.pid
        if self.core is not None:
            out["roscore"] = self.core.pid
            master = call(self.master, "getPid")
            if master and parent(master) == self.core.pid:
                out["rosmaster"] = master
            for pid in children(self.core.pid):
                if pid != master:
                    out.setdefault("rosout", pid)
        return out

    def close(self):
        pids = [pid for pid in (self.node(n)[1] for n in NODES) if self.launch and parent(pid or 0) == self.launch.pid]
        for p in (self.launch, self.core):
            if p is not None:
                stop(p)
        for pid in pids:  # roslaunch gives each node its own session: make sure none is left
            if pid and alive(pid):
                os.kill(pid, signal.SIGKILL)
