# WRITTEN by k8s/pin_digests.py: the digests of the built images every drone's overlay runs.
# Re-run the script after a build or push; do not edit by hand.
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
images:
- name: paced5g-edge
  newName: paced5g-edge
  digest: sha256:74223b9dbeef15510485a1691525e0626185215c021a95a5f3e401d83ab8b8ae
