"""The wiring proofs the deploy tests and the harness CLI run on a :class:`cluster.Harness`."""
import time

import manifests as m
from cluster import runnable
from kubelet import probe_budget, tail
from netns import HarnessError

from paced5g_msgs.master_watch import EXIT_CODE
from paced5g_sim.mission import procs


def prove_wiring(h, report):
    """Pods that can run come up, find the master by Service name and each other by pod address."""
    h.create_pods()
    missing = {name: runnable(p, h.devel) for name, p in h.pods.items()}
    missing = {k: v for k, v in missing.items() if v}
    for name in missing:
        del h.pods[name]
    report["not_runnable_yet"] = missing
    t0 = time.monotonic()
    h.start_pods()
    h.wait_ready()
    report["ready_s"] = round(time.monotonic() - t0, 1)
    graph = h.graph()
    report["registered"] = {}
    for pod in h.pods.values():
        inv = m.pod_invocation(pod.container)
        if inv is None:
            continue
        node = "/" + inv[2]
        uri = graph["nodes"].get(node)
        if not uri or "//%s:" % pod.ip not in uri:
            raise HarnessError("master has %s at %s, expected the pod address %s" % (node, uri, pod.ip))
        report["registered"][node] = uri
    return graph


def prove_topic_between_pods(h, report, topic="/reference", publisher="trajectory-generator"):
    """A subscriber in another pod's namespace receives `topic` over TCPROS from the publisher pod."""
    others = [p for n, p in h.pods.items() if n not in (publisher, h.master_pod().name)] or [h.master_pod()]
    got = h.echo(others[0], topic)
    report["echo"] = dict(got, from_pod=others[0].name)
    if got["publisher"] != "/" + m.pod_invocation(h.pods[publisher].container)[2]:
        raise HarnessError("%s came from %s" % (topic, got["publisher"]))
    return got


WATCH_LEAVES_S = 30.0  # a node container's own exit after the new master answers (measured: ~1 s)


def prove_master_restart_recovery(h, report):
    """Master restarted: every node container leaves by itself (its master_watch: the new master
    does not know it; exit EXIT_CODE) and its liveness probe fails (rospy does not re-register);
    after the container restarts a kubelet would do (restartPolicy Always), all are registered
    and ready again."""
    master = h.master_pod()
    nodes = [p for p in h.pods.values() if p is not master]
    before = h.master_pid()
    master.restart()
    h.wait_probe(master, "readinessProbe")
    t_ready = time.monotonic()
    after = h.master_pid()
    if after == before:
        raise HarnessError("the master answering at ros-master:11311 is still the old one (pid %d)" % before)
    report["master_pids"] = [before, after]
    report["watch_left_s"] = {}
    for p in nodes:
        if not procs.wait_until(lambda p=p: p.proc.poll() is not None, WATCH_LEAVES_S, 0.1):
            raise HarnessError("%s still runs %.0f s after the master restarted: its master_watch did not leave:\n%s"
                               % (p.name, WATCH_LEAVES_S, tail(p.log)))
        if p.proc.returncode != EXIT_CODE:
            raise HarnessError("%s exited %s, not master_watch's %d:\n%s" % (p.name, p.proc.returncode, EXIT_CODE,
                                                                           tail(p.log)))
        report["watch_left_s"][p.name] = round(time.monotonic() - t_ready, 1)  # upper bound: waited in turn
    for p in nodes:
        if p.probe("livenessProbe") == 0:
            raise HarnessError("%s: liveness still passes although the restarted master does not know it" % p.name)
    for p in nodes:
        p.restart()
    for p in nodes:
        for kind in ("startupProbe", "readinessProbe"):
            h.wait_probe(p, kind, timeout=probe_budget(p.container.get(kind)))
    report["restart_recovery"] = sorted(p.name for p in nodes)
