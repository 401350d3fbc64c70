# Cluster-wide objects every drone's stack relies on, applied once per cluster (before the first
# overlay): kubectl apply -k k8s/cluster. Kept out of the per-drone overlays on purpose: applied
# with each drone it would carry that drone's labels, and `kubectl delete -k` of one drone would
# delete it for all of them.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: paced5g
resources:
  - priority-class.yaml
