"""Processes for the deploy tests: each in its own session, stopped with its whole group."""
import os
import signal
import subprocess
import time


def start(argv, env, log_path):
    """Start argv with env, output to log_path, in a new session (so its children can be stopped)."""
    log = open(log_path, "ab")
    try:
        return subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    finally:
        log.close()


def stop(proc, timeout=10.0):
    """SIGINT (what roslaunch and rospy shut down cleanly on), then SIGKILL, to the process group;
    returns once the whole group is gone (as a container's processes are when it stops), so a
    restarted server never meets its predecessor still holding the port."""
    if proc.poll() is None:
        _kill_group(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
    if not wait_until(lambda: not _group_alive(proc.pid), timeout if proc.poll() is None else 5.0, 0.05):
        _kill_group(proc.pid, signal.SIGKILL)
        wait_until(lambda: not _group_alive(proc.pid), 5.0, 0.05)
    if proc.poll() is None:
        proc.wait(timeout=5.0)
    return proc.returncode


def _group_alive(pgid):
    """Any process left in the group (zombies waiting for their reaper count as gone)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    for pid in os.listdir("/proc"):
        if pid.isdigit():
            try:
                with open("/proc/%s/stat" % pid) as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                return True
    return False


def _kill_group(pgid, sig):
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def wait_until(cond, timeout, period=0.2):
    """Poll cond() until it is truthy (returned) or timeout [s] passes (returns the last value)."""
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value or time.monotonic() >= deadline:
            return value
        time.sleep(period)
