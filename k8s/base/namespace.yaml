# One namespace per drone stack: the overlays rename it (kustomize's namespace field).
# Pod Security Admission: every pod of the stack must pass the `restricted` profile, enforced (the
# API server rejects a pod that does not), audited and warned (kubectl prints why); the rules the
# pods meet are checked offline by tests/deploy/test_manifests.py (k8s/README.md, "Pod security").
apiVersion: v1
kind: Namespace
metadata:
  name: paced5g
  labels:
    pod-security.kubernetes.io/enforce: restricted
    pod-security.kubernetes.io/enforce-version: latest
    pod-security.kubernetes.io/audit: restricted
    pod-security.kubernetes.io/audit-version: latest
    pod-security.kubernetes.io/warn: restricted
    pod-security.kubernetes.io/warn-version: latest
