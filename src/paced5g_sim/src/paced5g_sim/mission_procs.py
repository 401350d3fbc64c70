"""Starting and stopping the processes of a simulated mission (ROS-free).

Every process gets its own session (process group), so stopping it also stops what it
spawned (roscore's rosmaster and rosout). Stopping is SIGINT first (rosbag closes its bag
cleanly on SIGINT, roslaunch shuts its nodes down), then SIGTERM, then SIGKILL, each with a
timeout. roslaunch puts every node in a session of its own, out of reach of the group
signal; so the descendants are listed before stopping and any still alive afterwards are
killed: a run never leaves a process behind.
"""
import os
import signal
import socket
import subprocess
import time


def free_port(kind=socket.SOCK_STREAM):
    """A port the kernel says is free on 127.0.0.1 now (TCP by default, UDP with SOCK_DGRAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout, what, interval=0.05):
    """Poll ``predicate`` until it is true; raise TimeoutError naming ``what`` otherwise."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return
        if time.monotonic() > deadline:
            raise TimeoutError("timed out after %.0f s waiting for %s" % (timeout, what))
        time.sleep(interval)


def _proc_name(pid):
    """A ROS node's __name:=, else the program name."""
    try:
        with open("/proc/%d/cmdline" % pid, "rb") as f:
            argv = [a.decode("utf-8", "replace") for a in f.read().split(b"\0") if a]
    except OSError:
        return None
    for a in argv:
        if a.startswith("__name:="):
            return a[len("__name:="):]
    prog = [os.path.basename(a) for a in argv[:3]]
    if prog and prog[0].startswith("python") and len(prog) > 1:
        return prog[2] if prog[1] == "-m" and len(prog) > 2 else prog[1]
    return prog[0] if prog else None


def resource_usage(pid):
    """(cpu seconds so far, peak RSS in MiB) of one living process, or None."""
    fields = _stat(pid)
    try:
        with open("/proc/%d/status" % pid) as f:
            hwm = [ln for ln in f if ln.startswith("VmHWM:")]
    except OSError:
        return None
    if not fields:
        return None
    ticks = os.sysconf("SC_CLK_TCK")
    cpu = (int(fields[11]) + int(fields[12])) / float(ticks)   # utime + stime
    rss = int(hwm[0].split()[1]) / 1024.0 if hwm else 0.0
    return cpu, rss


class ProcessGroup:
    """A set of named child processes stopped together, newest first."""

    def __init__(self, log_dir):
        self.log_dir = log_dir
        self.procs = []  # (name, Popen, log file)
        os.makedirs(log_dir, exist_ok=True)

    def start(self, name, argv, env=None):
        log = open(os.path.join(self.log_dir, name + ".log"), "wb")
        proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        self.procs.append((name, proc, log))
        return proc

    def usage(self):
        """Per process of the group and its descendants, alive now: name -> (cpu s, peak RSS MiB)."""
        out = {}
        for group, p, _ in self.procs:
            for pid in [p.pid] + _descendants(p.pid):
                name, use = _proc_name(pid), resource_usage(pid)
                if name and use:
                    name = "%s/%s" % (group, name.rstrip("0123456789_"))
                    prev = out.get(name, (0.0, 0.0))
                    out[name] = (prev[0] + use[0], max(prev[1], use[1]))
        return out

    def dead(self):
        """Names and exit codes of processes that ended on their own."""
        return [(n, p.returncode) for n, p, _ in self.procs if p.poll() is not None]

    def stop(self, name):
        for i, (n, p, log) in enumerate(self.procs):
            if n == name:
                _stop(p)
                log.close()
                del self.procs[i]
                return p.returncode
        raise KeyError(name)

    def stop_all(self):
        while self.procs:
            self.stop(self.procs[-1][0])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()


def _stat(pid):
    """The fields of /proc/<pid>/stat after the command name (index 0 is the state), or None."""
    try:
        with open("/proc/%s/stat" % pid) as f:
            return f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _descendants(pid):
    """PIDs of all living descendants of ``pid`` (Linux /proc)."""
    children = {}
    for entry in os.listdir("/proc"):
        fields = _stat(entry) if entry.isdigit() else None
        if fields:
            children.setdefault(int(fields[1]), []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _stop(proc, timeouts=(20.0, 5.0, 5.0)):
    family = _descendants(proc.pid)
    for sig, timeout in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), timeouts):
        if proc.poll() is not None:
            break
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            continue
    # The leader may end before its children are done (rosbag's wrapper exits on SIGINT while
    # its recorder still closes the bag): give the family time to finish, then kill what is left.
    _wait_gone(family, timeouts[0])
    for pid in family + ([proc.pid] if proc.poll() is None else []):
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    if proc.poll() is None:
        proc.wait(timeout=5.0)


def _alive(pid):
    fields = _stat(pid)
    return bool(fields) and fields[0] != "Z"


def _wait_gone(pids, timeout):
    deadline = time.monotonic() + timeout
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
