#!/usr/bin/env python3
"""Run the rendered edge manifests as processes in network namespaces: a cluster without a cluster.

Each Deployment becomes one "pod": its own network namespace with its own address on a private
bridge, its container run the way a kubelet and the image would run it. The onboard side (its own
master, the onboard tunnel, the simulator) lives in another namespace that reaches the edge only
through the link emulator, which runs in a third namespace and relays UDP to the tunnel Service's
endpoint (selector -> pod, targetPort). By concern:

  netns.py         network namespaces, veths, /etc/netns files (and their cleanup)
  kubelet.py       one pod: volumes, env, image paths, init containers, probes
  cluster.py       the kustomization's pods, Service names, bring-up, inspection
  proofs.py        the wiring proofs (registration at pod addresses, TCPROS between pods,
                   recovery from a master restart)
  netns_flight.py  scenario 1 through the pods, with the mission runner's flight pieces

  sudo python tests/deploy/netns_harness.py [--kustomization k8s/overlays/drone1] [--fly]
Needs root, iproute2, kubectl, and a built devel space (source scripts/env.sh).
"""
import argparse
import json
import sys

import manifests as m
from cluster import Harness, new_tunnel_secret
from netns_flight import NotReady, fly_scenario1
from proofs import prove_master_restart_recovery, prove_topic_between_pods, prove_wiring


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kustomization", default="k8s/overlays/drone1")
    ap.add_argument("--fly", action="store_true", help="also fly scenario 1 (needs every node)")
    ap.add_argument("--workdir", help="keep pod logs and volumes here")
    args = ap.parse_args(argv)
    report = {"kustomization": args.kustomization}
    objs = m.render(args.kustomization)
    with Harness(objs, workdir=args.workdir, secrets=new_tunnel_secret()) as h:
        try:
            prove_wiring(h, report)
            if "trajectory-generator" in h.pods:
                prove_topic_between_pods(h, report)
            prove_master_restart_recovery(h, report)
            if args.fly:
                fly_scenario1(h, report)
        except NotReady as e:
            report["flight"] = str(e)
        finally:
            report["workdir"] = h.workdir
            print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
