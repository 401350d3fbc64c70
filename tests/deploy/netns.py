"""Network namespaces of one harness run: a pod bridge, point-to-point links, /etc/netns files.

Only namespaces, veths and /etc/netns entries this run creates are touched (named
p5dep<pid>n<run>-*), all inside 10.213.0.0/16, and nothing is routed out. ``Netns.remove``
undoes all of it; leftovers of a killed run (its pid gone) are removed at the next start.
"""
import glob
import os
import re
import shutil
import subprocess

POD_NET = "10.213.0"      # the pods' bridge: .1 is nobody, pods from .10, the link's edge side .250
DRONE_NET = "10.213.1"    # drone <-> link only
LINK_EDGE_IP = POD_NET + ".250"
LINK_DRONE_IP = DRONE_NET + ".1"
DRONE_IP = DRONE_NET + ".2"


class HarnessError(RuntimeError):
    """A pod did not come up, a probe did not answer, or the wiring is not as configured."""


def sh(*argv, check=True):
    res = subprocess.run(list(argv), capture_output=True, text=True)
    if check and res.returncode != 0:
        raise HarnessError("%s: %s" % (" ".join(argv), res.stderr.strip()))
    return res


class Netns:
    """Namespaces, veths and /etc/netns files of one run; remove() undoes all of it."""

    def __init__(self, prefix):
        self.prefix = prefix
        self.names = []
        self.bridge_ns = self._add("net")
        sh("ip", "-n", self.bridge_ns, "link", "add", "br0", "type", "bridge")
        sh("ip", "-n", self.bridge_ns, "link", "set", "br0", "up")

    @staticmethod
    def remove_stale(base="p5dep"):
        """Namespaces of earlier runs of this harness whose process is gone."""
        for ns in sh("ip", "netns", "list").stdout.split("\n"):
            mt = re.match(r"^(%s(\d+))n\d+-\S+" % base, ns)
            if mt and not os.path.exists("/proc/%s" % mt.group(2)):
                sh("ip", "netns", "del", ns.split()[0], check=False)
        for d in glob.glob("/etc/netns/%s*" % base):
            mt = re.match(r"^%s(\d+)n\d+-" % base, os.path.basename(d))
            if mt and not os.path.exists("/proc/%s" % mt.group(1)):
                shutil.rmtree(d, ignore_errors=True)

    def _add(self, short):
        name = "%s-%s" % (self.prefix, short)
        sh("ip", "netns", "add", name)
        self.names.append(name)
        sh("ip", "-n", name, "link", "set", "lo", "up")
        return name

    def host(self, short, ip):
        """A namespace with `ip`/24 on the pod bridge."""
        name = self._add(short)
        port = "v%d" % len(self.names)
        sh("ip", "-n", self.bridge_ns, "link", "add", port, "type", "veth", "peer", "name", "eth0", "netns", name)
        sh("ip", "-n", self.bridge_ns, "link", "set", port, "master", "br0", "up")
        sh("ip", "-n", name, "addr", "add", ip + "/24", "dev", "eth0")
        sh("ip", "-n", name, "link", "set", "eth0", "up")
        return name

    def point_to_point(self, short, ip, peer_ns, peer_ip, ifname="drone0"):
        """A namespace joined to peer_ns by one veth pair only (its own /24, no routes beyond)."""
        name = self._add(short)
        sh("ip", "-n", name, "link", "add", "eth0", "type", "veth", "peer", "name", ifname, "netns", peer_ns)
        sh("ip", "-n", name, "addr", "add", ip + "/24", "dev", "eth0")
        sh("ip", "-n", name, "link", "set", "eth0", "up")
        sh("ip", "-n", peer_ns, "addr", "add", peer_ip + "/24", "dev", ifname)
        sh("ip", "-n", peer_ns, "link", "set", ifname, "up")
        return name

    def write_etc(self, ns, hosts):
        """/etc/netns/NS/{hosts,resolv.conf}: the Service names, and no resolver to leak to."""
        d = os.path.join("/etc/netns", ns)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "hosts"), "w") as f:
            f.write("127.0.0.1 localhost\n::1 localhost\n")
            for ip, names in hosts:
                f.write("%s %s\n" % (ip, " ".join(names)))
        with open(os.path.join(d, "resolv.conf"), "w") as f:
            f.write("# netns harness: names come from hosts only\noptions timeout:1 attempts:1\n")

    def remove(self):
        for ns in reversed(self.names):
            sh("ip", "netns", "del", ns, check=False)
            shutil.rmtree(os.path.join("/etc/netns", ns), ignore_errors=True)
        self.names = []


def exec_prefix(ns):
    """The argv prefix that runs a command in namespace ``ns``."""
    return ["ip", "netns", "exec", ns]
