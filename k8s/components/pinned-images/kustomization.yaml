# WRITTEN by k8s/pin_digests.py: the digests of the built images every drone's overlay runs.
# Re-run the script after a build or push; do not edit by hand.
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
images:
- name: paced5g-edge
  newName: paced5g-edge
  digest: sha256:34adc9482d53b9a0f1a13c8e6532a1ba2d4cf04e5a0540de6b8141ffecb0b956
