#!/usr/bin/env python3
"""Write drone N's kustomize overlay: one command per drone, for 1 drone or 20.

  k8s/new_drone.py 3                 k8s/overlays/drone3/kustomization.yaml
  k8s/new_drone.py 3 --site north    ... and only on edge nodes labelled paced5g.io/radio-site=north
  k8s/new_drone.py 3 --shared-cpu    ... with its latency-critical pods Burstable (no exclusive cores)
  kubectl apply -k k8s/overlays/drone3

What a drone's overlay decides, and nothing else (the stack itself is k8s/base, its parameters the
ConfigMap k8s/sync_config.py makes from the packages' config/, its images k8s/components/pinned-images):
- namespace paced5g-droneN: its own ROS master and graph, NetworkPolicies, disruption budget;
- the tunnel's NodePort, 30469 + N (drone1 30470, drone2 30471; --node-port to choose another);
- the name of the tunnel key Secret the operator creates in that namespace (paced5g-tunnel-key);
- the label paced5g.io/drone=droneN on every object and pod; optionally the radio site, and
  shared cores instead of exclusive ones for the latency-critical pods (--shared-cpu).
drone1 and drone2 are this script's output too (tests/deploy/test_new_drone.py checks it).
"""
import argparse
import os
import re
import sys

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OVERLAYS = os.path.join(ROOT, "k8s", "overlays")
BASE = os.path.join(ROOT, "k8s", "base")
PINNED = os.path.join(ROOT, "k8s", "components", "pinned-images")
SHARED_CPU = os.path.join(ROOT, "k8s", "components", "shared-cpu")
MAX_DRONES = 999
NODE_PORT_BASE = 30469                 # drone N dials NodePort 30469 + N
NODE_PORT_RANGE = (30000, 32767)       # the API server's default --service-node-port-range
SECRET = "paced5g-tunnel-key"
SITE_LABEL = "paced5g.io/radio-site"


class DroneError(Exception):
    """A drone number, port or name the cluster would refuse or that collides with another drone."""


def drone_name(n):
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_DRONES:
        raise DroneError("drone number must be an integer 1..%d, got %r" % (MAX_DRONES, n))
    return "drone%d" % n


def default_node_port(n):
    drone_name(n)
    return NODE_PORT_BASE + n


def _label_value(value, what):
    """A Kubernetes label value (<= 63 characters of [A-Za-z0-9._-], alphanumeric at both ends)."""
    if not re.match(r"^([A-Za-z0-9]([A-Za-z0-9._-]{0,61}[A-Za-z0-9])?)$", value or ""):
        raise DroneError("%s %r is no valid label value" % (what, value))
    return value


def _dns_label(value, what):
    if not re.match(r"^[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?$", value or ""):
        raise DroneError("%s %r is no DNS-1123 label (lower case, digits, '-', <= 63)" % (what, value))
    return value


def overlay_text(n, node_port=None, secret=SECRET, site=None, overlay_dir=None, shared_cpu=False):
    """The kustomization.yaml of drone N's overlay, placed in overlay_dir (for the relative paths)."""
    name = drone_name(n)
    port = default_node_port(n) if node_port is None else node_port
    if not NODE_PORT_RANGE[0] <= port <= NODE_PORT_RANGE[1]:
        raise DroneError("NodePort %d is outside %d-%d" % ((port,) + NODE_PORT_RANGE))
    _dns_label(secret, "Secret name")
    overlay_dir = overlay_dir or os.path.join(OVERLAYS, name)
    base = os.path.relpath(BASE, overlay_dir)
    pinned = os.path.relpath(PINNED, overlay_dir)
    lines = [
        "# WRITTEN by k8s/new_drone.py %d: drone %d's own edge stack; kubectl apply -k <this directory>" % (n, n),
        "# Its own namespace (so its own ROS master and graph), its own tunnel Secret (created in that",
        "# namespace, see k8s/README.md), its own UDP NodePort; the images pinned by digest. Re-run the",
        "# script instead of editing.",
        "apiVersion: kustomize.config.k8s.io/v1beta1",
        "kind: Kustomization",
        "namespace: paced5g-%s" % name,
        "resources:",
        "  - %s" % base,
        "components:",
        "  - %s" % pinned,
    ]
    if shared_cpu:
        lines += ["  - %s" % os.path.relpath(SHARED_CPU, overlay_dir)]
    lines += [
        "labels:",
        "  - pairs:",
        "      paced5g.io/drone: %s" % name,
        "    includeTemplates: true",
        "patches:",
        "  - target:",
        "      kind: Service",
        "      name: udp-tunnel-public",
        "    patch: |-",
        "      - op: add",
        "        path: /spec/ports/0/nodePort",
        "        value: %d" % port,
        "  - patch: |-",
        "      apiVersion: apps/v1",
        "      kind: Deployment",
        "      metadata:",
        "        name: udp-tunnel",
        "      spec:",
        "        template:",
        "          spec:",
        "            volumes:",
        "              - name: tunnel-key",
        "                secret:",
        "                  secretName: %s" % secret,
    ]
    if site is not None:
        _label_value(site, "radio site")
        lines += [
            "  - target:",
            "      kind: Deployment",
            "    patch: |-",
            "      - op: add",
            "        path: /spec/template/spec/affinity/nodeAffinity/requiredDuringSchedulingIgnoredDuringExecution/nodeSelectorTerms/0/matchExpressions/-",
            "        value: {key: %s, operator: In, values: [\"%s\"]}" % (SITE_LABEL, site),
        ]
    return "\n".join(lines) + "\n"


def node_ports_in_use(root=OVERLAYS, skip=None):
    """{NodePort: overlay} the overlays under root give the tunnel (JSON patches of udp-tunnel-public)."""
    used = {}
    if not os.path.isdir(root):
        return used
    for d in sorted(os.listdir(root)):
        path = os.path.join(root, d, "kustomization.yaml")
        if d == skip or not os.path.isfile(path):
            continue
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
        for p in doc.get("patches", []):
            if (p.get("target") or {}).get("name") != "udp-tunnel-public":
                continue
            for op in yaml.safe_load(p.get("patch", "")) or []:
                if isinstance(op, dict) and op.get("path", "").endswith("/nodePort"):
                    used[int(op["value"])] = d
    return used


def write(n, root=OVERLAYS, node_port=None, secret=SECRET, site=None, force=False, shared_cpu=False):
    """Write drone N's overlay under root; returns its path. Refuses a NodePort another overlay uses,
    and an existing overlay that differs (unless force)."""
    name = drone_name(n)
    port = default_node_port(n) if node_port is None else node_port
    taken = node_ports_in_use(root, skip=name)
    if port in taken:
        raise DroneError("NodePort %d is already %s's" % (port, taken[port]))
    out_dir = os.path.join(root, name)
    text = overlay_text(n, port, secret, site, out_dir, shared_cpu)
    path = os.path.join(out_dir, "kustomization.yaml")
    if os.path.exists(path) and not force:
        with open(path) as f:
            if f.read() != text:
                raise DroneError("%s exists and differs (--force to overwrite)" % path)
    os.makedirs(out_dir, exist_ok=True)
    with open(path, "w") as f:
        f.write(text)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("n", type=int, help="the drone's number, 1..%d" % MAX_DRONES)
    ap.add_argument("--node-port", type=int, help="the tunnel's NodePort (default 30469 + N)")
    ap.add_argument("--secret", default=SECRET, help="the tunnel key Secret's name in the drone's namespace")
    ap.add_argument("--site", help="only edge nodes labelled %s=SITE" % SITE_LABEL)
    ap.add_argument("--shared-cpu", action="store_true",
                    help="the latency-critical pods Burstable on shared cores (k8s/components/shared-cpu)")
    ap.add_argument("--root", default=OVERLAYS, help="where the overlays live (default k8s/overlays)")
    ap.add_argument("--force", action="store_true", help="overwrite an existing overlay that differs")
    args = ap.parse_args(argv)
    try:
        path = write(args.n, os.path.abspath(args.root), args.node_port, args.secret, args.site, args.force,
                     args.shared_cpu)
    except DroneError as e:
        print("new_drone: %s" % e, file=sys.stderr)
        return 2
    print("new_drone: wrote %s (namespace paced5g-drone%d, NodePort %d, Secret %s)"
          % (os.path.relpath(path), args.n, args.node_port or default_node_port(args.n), args.secret))
    return 0


if __name__ == "__main__":
    sys.exit(main())
