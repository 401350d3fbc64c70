"""The one process helper: start a program in its own session, stop it with all it spawned (ROS-free).

Used by the mission runner and by the deployment tests (tests/deploy), so that both stop a
process the same way. Every process gets its own session (process group), so a signal to the
group also reaches what it spawned (roscore's rosmaster and rosout). Stopping is SIGINT first
(rosbag closes its bag cleanly on SIGINT, roslaunch and rospy shut down), then SIGTERM, then
SIGKILL, each with a timeout. roslaunch puts every node in a session of its own, out of reach
of the group signal; so the descendants are listed before stopping, and whatever of them or of
the group is still alive afterwards is killed. ``stop`` returns only once all of it is gone (as
a container's processes are when it stops), so a restarted server never meets its predecessor
still holding the port, and a run never leaves a process behind.
"""
import os
import signal
import socket
import subprocess
import time

STOP_TIMEOUTS = (20.0, 5.0, 5.0)  # [s] after SIGINT, SIGTERM, SIGKILL


def free_port(kind=socket.SOCK_STREAM):
    """A port the kernel says is free on 127.0.0.1 now (TCP by default, UDP with SOCK_DGRAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(cond, timeout, interval=0.2):
    """Poll ``cond()`` until it is truthy or ``timeout`` [s] passes; returns its last value."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value or time.monotonic() >= deadline:
            return value
        time.sleep(interval)


def wait_for(predicate, timeout, what, interval=0.05):
    """Like ``wait_until``, but raise TimeoutError naming ``what`` when the time is up."""
    if not wait_until(predicate, timeout, interval):
        raise TimeoutError("timed out after %.0f s waiting for %s" % (timeout, what))


def start(argv, env, log_path, append=True):
    """Start ``argv`` with ``env`` in a new session, stdout and stderr to ``log_path``, appended
    (a restarted process adds to its predecessor's log) or, with ``append`` False, from empty."""
    with open(log_path, "ab" if append else "wb") as log:
        return subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)


def stop(proc, timeouts=STOP_TIMEOUTS):
    """Stop ``proc``, its process group and its descendants (see the module doc); returns its exit code."""
    # Descendants only while the pid is ours (not yet reaped); a group id is never reused while
    # the group has members, so the group is safe to look up at any time.
    family = _family(proc.pid, proc.poll() is None)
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

    def left():
        return {p for p in family | _family(proc.pid, False) if alive(p)}

    wait_until(lambda: not left(), timeouts[0], 0.05)
    for pid in left():
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    if proc.poll() is None:
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:   # unkillable (stuck in the kernel): say so, go on
            pass
    wait_until(lambda: not left(), 5.0, 0.05)
    return proc.returncode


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


def machine_usage():
    """(busy, steal) CPU seconds of the whole machine since boot, summed over its cores (Linux
    /proc/stat: user + nice + system + irq + softirq + steal, and steal, the time a virtual
    machine's hypervisor gave its cores to someone else); None where unreadable."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[1:9])
    except (OSError, ValueError):
        return None
    ticks = float(os.sysconf("SC_CLK_TCK"))
    return (user + nice + system + irq + softirq + steal) / ticks, steal / ticks


class ProcessGroup:
    """A set of named child processes, each logging to ``<log_dir>/<name>.log``, stopped
    together newest first (use as a context manager)."""

    def __init__(self, log_dir):
        self.log_dir = log_dir
        self.procs = []  # (name, Popen)
        self._started = {}      # name -> (argv, env) of its last start: its log is appended to, it can restart
        self._transient = set()  # names expected to end on their own (not reported by dead())
        os.makedirs(log_dir, exist_ok=True)

    def log_path(self, name):
        return os.path.join(self.log_dir, name + ".log")

    def start(self, name, argv, env=None, transient=False):
        """Start a named process; the first start of a name in this group begins a fresh log (a
        re-run into the same directory never shows the last run's tail), a restart appends.
        ``transient``: it is meant to end by itself (a one-shot tool), so :meth:`dead` skips it."""
        proc = start(argv, env, self.log_path(name), append=name in self._started)
        self._started[name] = (list(argv), env)
        if transient:
            self._transient.add(name)
        self.procs.append((name, proc))
        return proc

    def restart(self, name):
        """Start ``name`` again with the command and environment of its last start (what a
        supervisor does after it died); whatever is left of the old one is stopped first."""
        argv, env = self._started[name]
        if any(n == name for n, _ in self.procs):
            self.stop(name)
        return self.start(name, argv, env, transient=name in self._transient)

    def proc(self, name):
        """The Popen of the living entry ``name``."""
        for n, p in self.procs:
            if n == name:
                return p
        raise KeyError(name)

    def node_pids(self, name, node):
        """PIDs of the living descendants of process ``name`` that are the ROS node ``node``
        (``__name:=node``), e.g. one node under a roslaunch."""
        return sorted(pid for pid in _descendants(self.proc(name).pid) if _proc_name(pid) == node)

    def kill_tree(self, name, sig=signal.SIGKILL):
        """Signal process ``name`` and all its descendants at once (a crash, not a stop: nothing
        is waited for); returns the PIDs signalled."""
        leader = self.proc(name).pid
        pids = [leader] + sorted(_descendants(leader))
        return kill(pids, sig)

    def usage(self):
        """Per process of the group and its descendants, alive now: name -> (cpu s, peak RSS MiB)."""
        out = {}
        for group, p in self.procs:
            for pid in [p.pid] + sorted(_descendants(p.pid)):
                name, use = _proc_name(pid), resource_usage(pid)
                if name and use:
                    name = "%s/%s" % (group, name.rstrip("0123456789_"))
                    prev = out.get(name, (0.0, 0.0))
                    out[name] = (prev[0] + use[0], max(prev[1], use[1]))
        return out

    def dead(self):
        """Names and exit codes of processes that ended on their own (transient ones aside)."""
        return [(n, p.returncode) for n, p in self.procs if p.poll() is not None and n not in self._transient]

    def stop(self, name):
        for i, (n, p) in enumerate(self.procs):
            if n == name:
                del self.procs[i]
                return stop(p)
        raise KeyError(name)

    def stop_all(self):
        """Stop every process, newest first, even when stopping one of them fails; then raise
        the first failure."""
        first = None
        while self.procs:
            try:
                self.stop(self.procs[-1][0])
            except Exception as e:  # noqa: BLE001 - the others must still be stopped
                first = first or e
        if first is not None:
            raise first

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()


def kill(pids, sig=signal.SIGKILL):
    """Send ``sig`` to each PID that still exists; returns those signalled."""
    done = []
    for pid in pids:
        try:
            os.kill(pid, sig)
            done.append(pid)
        except (ProcessLookupError, PermissionError):
            pass
    return done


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


def _stat(pid):
    """The fields of /proc/<pid>/stat after the command name (0 state, 1 ppid, 2 pgrp), or None."""
    try:
        with open("/proc/%s/stat" % pid) as f:
            return f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _table():
    """pid -> (ppid, pgrp) of every living (non-zombie) process (Linux /proc)."""
    out = {}
    for entry in os.listdir("/proc"):
        fields = _stat(entry) if entry.isdigit() else None
        if fields and fields[0] != "Z":
            out[int(entry)] = (int(fields[1]), int(fields[2]))
    return out


def _descendants(pid, table=None):
    """PIDs of all living descendants of ``pid``."""
    children = {}
    for child, (parent, _) in (table or _table()).items():
        children.setdefault(parent, []).append(child)
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _family(pid, descendants=True):
    """Living members of the process group ``pid`` leads and (``descendants``) its descendants,
    ``pid`` itself excluded."""
    table = _table()
    group = {p for p, (_, pgrp) in table.items() if pgrp == pid}
    return ((_descendants(pid, table) if descendants else set()) | group) - {pid}


def alive(pid):
    """The process runs (a zombie its parent has not reaped yet is dead)."""
    fields = _stat(pid)
    return bool(fields) and fields[0] != "Z"
