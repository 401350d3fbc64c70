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
    """SIGINT (what roslaunch and rospy shut down cleanly on), then SIGKILL, to the process group."""
    if proc.poll() is not None:
        _kill_group(proc.pid, signal.SIGKILL)  # leftover children of an exited leader
        return proc.returncode
    for sig, wait in ((signal.SIGINT, timeout), (signal.SIGKILL, 5.0)):
        _kill_group(proc.pid, sig)
        try:
            return proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
    return proc.poll()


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
