# For an edge without the static CPU manager, or one that must pack drones densely: the four
# latency-critical pods back to Burstable, requesting about twice their measured mean CPU (k8s/README.md,
# "Resources": a drone then reserves ~0.8 CPU instead of 4, and its pods share cores with others).
# Limits stay at one CPU, never less: a lower quota throttles a burst of steps for the rest of a 100 ms
# CFS period. Include it with `k8s/new_drone.py N --shared-cpu`.
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
patches:
  - target:
      kind: Deployment
      name: mpc
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: 120m
  - target:
      kind: Deployment
      name: (optimizer|state-estimator|udp-tunnel)
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources/requests/cpu
        value: 200m
