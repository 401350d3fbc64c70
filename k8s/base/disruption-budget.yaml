# No voluntary eviction of any of the drone's six pods while the stack runs: a `kubectl drain` or a
# cluster autoscaler's scale-down would otherwise take the control loop away in flight (each
# Deployment has one replica, so an eviction is an outage, not a move). Land the drone first, then
# drain (k8s/README.md, "Draining an edge node"). Deployment rollouts and crashes are not evictions:
# this budget never stops `kubectl apply` or a restart.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: paced5g-control
spec:
  maxUnavailable: 0
  selector:
    matchLabels:
      app.kubernetes.io/part-of: paced5g
