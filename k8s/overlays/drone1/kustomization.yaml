# Drone 1's own edge stack: kubectl apply -k k8s/overlays/drone1
# Its own namespace (so its own ROS master and graph), its own tunnel Secret (created in that
# namespace, see k8s/README.md) and its own UDP NodePort.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: paced5g-drone1
resources:
  - ../../base
labels:
  - pairs:
      paced5g.io/drone: drone1
    includeTemplates: true
patches:
  - target:
      kind: Service
      name: udp-tunnel-public
    patch: |-
      - op: add
        path: /spec/ports/0/nodePort
        value: 30470
