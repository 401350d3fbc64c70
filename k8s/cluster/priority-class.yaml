# The drone's control loop: all six pods (an aircraft in flight has none to spare; without the
# master, the reference or the tunnel it is lost as surely as without the MPC). Higher than any
# ordinary workload, so these pods are scheduled first, may preempt lower-priority pods on the edge
# nodes to get placed, and are the last the kubelet evicts under node pressure among pods using
# more than they requested; below the system classes (system-node-critical 2000001000,
# system-cluster-critical 2000000000), which the node and cluster DNS need.
apiVersion: scheduling.k8s.io/v1
kind: PriorityClass
metadata:
  name: paced5g-control
value: 1000000
globalDefault: false
preemptionPolicy: PreemptLowerPriority
description: "PACED-5G: a drone's edge control stack (k8s/README.md, Placement and priority)"
