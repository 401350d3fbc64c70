"""The ROS graphs of parts 2 and 3: one or two masters, the two udp_tunnel nodes, the probes."""
import os
import signal
import socket
import subprocess
import sys
import time

from tunnelbench.common import SCRIPT, free_port


class Graphs:
    """Masters, tunnel nodes and probes for one ROS run; everything stopped in close()."""

    def __init__(self, tunnel, tmp, bench_config=None):
        self.procs = []
        self.tunnel_pids = {}
        self.tmp = tmp
        self.uri_o = "http://127.0.0.1:%d" % free_port(socket.SOCK_STREAM)
        self.uri_e = "http://127.0.0.1:%d" % free_port(socket.SOCK_STREAM) if tunnel else self.uri_o
        for uri in sorted({self.uri_o, self.uri_e}):
            self._start(["roscore", "-p", uri.rsplit(":", 1)[1]], uri, quiet=True)
        for uri in sorted({self.uri_o, self.uri_e}):
            self._wait_master(uri)
        if tunnel:
            key = os.path.join(tmp, "bench.key")
            if not os.path.exists(key):
                from paced5g_tunnel import keyfile
                keyfile.write_key_file(key)
            port = self.edge_port = free_port()
            common = ["roslaunch", "--no-summary", "paced5g_tunnel", "tunnel.launch", "key_file:=" + key]
            for role, uri, extra in (("edge", self.uri_e, ["listen:=127.0.0.1:%d" % port]),
                                     ("onboard", self.uri_o, ["peer:=127.0.0.1:%d" % port, "listen:=127.0.0.1:0"])):
                if bench_config:
                    extra = extra + ["config:=" + bench_config[role]]
                p = self._start(common + ["role:=" + role] + extra, uri, quiet=True)
                self.tunnel_pids[role] = p

    def _start(self, cmd, uri, quiet=False, capture=False):
        env = dict(os.environ, ROS_MASTER_URI=uri)
        out = subprocess.PIPE if capture else (subprocess.DEVNULL if quiet else None)
        p = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=out, text=True,
                             stderr=subprocess.DEVNULL if quiet else None)
        self.procs.append(p)
        return p

    @staticmethod
    def _wait_master(uri):
        import rosgraph
        m = rosgraph.Master("/bench", master_uri=uri)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                m.getPid()
                return
            except Exception:
                time.sleep(0.1)
        raise RuntimeError("master %s did not start" % uri)

    def node_pid(self, role):
        """pid of the udp_tunnel process started by this role's roslaunch."""
        parent = self.tunnel_pids[role].pid
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            for d in os.listdir("/proc"):
                if not d.isdigit():
                    continue
                try:
                    with open("/proc/%s/stat" % d) as f:
                        ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                    with open("/proc/%s/cmdline" % d, "rb") as f:
                        cmd = f.read()
                except OSError:
                    continue
                if ppid == parent and b"udp_tunnel" in cmd:
                    return int(d)
            time.sleep(0.2)
        raise RuntimeError("no udp_tunnel process under roslaunch %d" % parent)

    def probe(self, which, *argv):
        return self._start([sys.executable, SCRIPT, "--probe", which] + list(argv),
                           self.uri_e if which == "edge" else self.uri_o, capture=True)

    def close(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in reversed(self.procs):
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)
