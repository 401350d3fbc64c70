# Drone 2's own edge stack: kubectl apply -k k8s/overlays/drone2
# Its own namespace (so its own ROS master and graph), its own tunnel Secret (created in that
# namespace, see k8s/README.md) and its own UDP NodePort.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: paced5g-drone2
resources:
  - ../../base
labels:
  - pairs:
      paced5g.io/drone: drone2
    includeTemplates: true
patches:
  - target:
      kind: Service
      name: udp-tunnel-public
    patch: |-
      - op: add
        path: /spec/ports/0/nodePort
        value: 30471
