# One namespace per drone stack: the overlays rename it (kustomize's namespace field).
apiVersion: v1
kind: Namespace
metadata:
  name: paced5g
