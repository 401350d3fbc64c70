# WRITTEN by k8s/new_drone.py 1: drone 1's own edge stack; kubectl apply -k <this directory>
# Its own namespace (so its own ROS master and graph), its own tunnel Secret (created in that
# namespace, see k8s/README.md), its own UDP NodePort; the images pinned by digest. Re-run the
# script instead of editing.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: paced5g-drone1
resources:
  - ../../base
components:
  - ../../components/pinned-images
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
  - patch: |-
      apiVersion: apps/v1
      kind: Deployment
      metadata:
        name: udp-tunnel
      spec:
        template:
          spec:
            volumes:
              - name: tunnel-key
                secret:
                  secretName: paced5g-tunnel-key
