#!/usr/bin/env bash
# Build the edge and onboard images of docker/Dockerfile here, with no Docker engine and no
# registry (issue #15): buildah (daemonless) builds the Dockerfile's Debian variant FROM a
# debian:bookworm made locally, the bare Debian 12 root file system that scripts/fresh_machine.sh
# caches (mmdebstrap, minbase), imported into buildah's store. The same Dockerfile, unchanged,
# still builds on ros:noetic-ros-base with `docker build` where a registry is reachable
# (docker/README.md).
#
# Usage: docker/build.sh [--targets "edge onboard"] [--version V (default 0.1.0)] [--no-cache]
#                        [--out DIR (default .paced5g/images)] [--context DIR (default the checkout)]
# Makes localhost/paced5g-<target>:<V>-bookworm, writes DIR/images.json (per target: image name,
# id, digest, size, build seconds) and DIR/build-<target>.log; prints a table.
# Exit: 0 built, 1 a build failed, 3 cannot build here (the reason is printed: not root, no
# buildah, no base).
#
# Why these buildah options:
#   --isolation chroot  buildah's default (oci: crun) cannot start a container on a host whose
#                       cgroups are hybrid (v1 controllers plus a cgroup2 tree with controllers, as
#                       on the project's CI machine: "cgroups in hybrid mode not supported"); the
#                       chroot isolation needs no cgroups and runs each RUN as root in a chroot.
#   --format docker     the Dockerfile's SHELL (bash, pipefail) is honoured in Docker format only.
#   --layers            every step is cached in buildah's store: a second build with unchanged
#                       inputs reuses all of them; a source change re-runs from `COPY src/` only
#                       (the apt layer sits before it, keyed by the package.xml files).
#   --pull=never        FROM debian:bookworm must be the local one: nothing is pulled.
set -uo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/../scripts/common.sh"
{

targets="edge onboard" version=0.1.0 no_cache=() out="$PACED5G_STATE/images" context="$PACED5G_ROOT"
while [ $# -gt 0 ]; do
  case "$1" in
    --targets) targets="$2"; shift ;;
    --version) version="$2"; shift ;;
    --no-cache) no_cache=(--no-cache) ;;
    --out) out="$2"; shift ;;
    --context) context="$2"; shift ;;   # a copy of the checkout's src/, docker/, requirements.txt
    *) sed -n '/^# Usage/,/^# Exit/p' "${BASH_SOURCE[0]}" >&2; exit 2 ;;
  esac
  shift
done
BASE=docker.io/library/debian:bookworm   # what FROM debian:bookworm resolves to in the store
say() { log "images: $*"; }
cannot() { say "CANNOT BUILD HERE: $*"; exit 3; }

[ "$(id -u)" -eq 0 ] || cannot "not root (buildah's chroot isolation and its store need root here)"
command -v buildah >/dev/null 2>&1 || cannot "no buildah (apt-get install buildah; scripts/setup.sh --tests does)"
mkdir -p "$out"

# --- the base: fresh_machine.sh's cached bare Debian 12 (made there if missing), imported once
# per tar. Two changes make it the debian:bookworm an image expects: git (the fresh-machine check
# wants it, debian:bookworm has none) is purged, and the official image's PATH and CMD are set
# (the Dockerfile's ENV PATH=/opt/paced5g/venv/bin:$PATH extends the base's). The host's extra
# CAs go in as in fresh_machine.sh (a TLS-inspecting proxy: apt and pip inside the build reach
# the mirror and PyPI through it); ca-certificates, when the build installs it, keeps them.
tar="$(bash "$PACED5G_ROOT/scripts/fresh_machine.sh" --base-only --results "")" && [ -f "$tar" ] \
  || cannot "no bare Debian 12 root file system (scripts/fresh_machine.sh --base-only: ${tar:-nothing})"
ca_sum="$(cat /usr/local/share/ca-certificates/* /etc/ssl/certs/ca-certificates.crt 2>/dev/null | sha256sum | cut -c1-16)"
base_id="$(basename "$tar" .tar)-ca$ca_sum"
have="$(buildah inspect --type image --format '{{index .OCIv1.Config.Labels "io.paced5g.base"}}' "$BASE" 2>/dev/null)"
t0=$SECONDS
if [ "$have" = "$base_id" ]; then
  say "base $BASE: imported already ($base_id)"
else
  say "base $BASE: importing $tar"
  c="$(buildah from --quiet scratch)" || cannot "buildah from scratch failed (buildah's store?)"
  {
    buildah add --quiet "$c" "$tar" / >/dev/null \
      && buildah run --isolation chroot "$c" -- sh -c 'DEBIAN_FRONTEND=noninteractive apt-get purge -y -qq --auto-remove git >/dev/null' \
      && if compgen -G "/usr/local/share/ca-certificates/*" >/dev/null; then
           buildah copy --quiet "$c" /usr/local/share/ca-certificates/ /usr/local/share/ca-certificates/ >/dev/null; fi \
      && if [ -f /etc/ssl/certs/ca-certificates.crt ]; then
           buildah copy --quiet "$c" /etc/ssl/certs/ca-certificates.crt /etc/ssl/certs/ca-certificates.crt >/dev/null; fi \
      && buildah config --env PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin --cmd bash \
           --label io.paced5g.base="$base_id" "$c" \
      && buildah commit --quiet --rm "$c" "$BASE" >/dev/null
  } || { buildah rm "$c" >/dev/null 2>&1; say "FAILED: importing the base"; exit 1; }
fi
base_s=$((SECONDS - t0))

# --- the images
cd "$context" || exit 1
failed=""
json="{"
printf '\n| image | built in | size | id |\n|---|---|---|---|\n' > "$out/summary.md"
for target in $targets; do
  image="localhost/paced5g-$target:$version-bookworm"
  say "building $image (--target $target; log: $out/build-$target.log)"
  t0=$SECONDS
  buildah bud --isolation chroot --format docker --layers --pull=never "${no_cache[@]}" \
    --ignorefile docker/Dockerfile.dockerignore -f docker/Dockerfile \
    --build-arg BASE_IMAGE=debian:bookworm --target "$target" -t "$image" . > "$out/build-$target.log" 2>&1
  st=$?
  took=$((SECONDS - t0))
  if [ "$st" -ne 0 ]; then
    tail -n 30 "$out/build-$target.log"
    failed="$failed $target"
    continue
  fi
  id="$(buildah inspect --type image --format '{{.FromImageID}}' "$image")"
  digest="$(buildah inspect --type image --format '{{.FromImageDigest}}' "$image")"
  size="$(buildah images --noheading --format '{{.Size}}' "$image" | head -1)"
  # the layers' uncompressed sizes, from the manifest (buildah's store keeps them uncompressed)
  bytes="$(buildah inspect --type image "$image" \
    | python3 -c 'import json, sys; print(sum(x["size"] for x in json.loads(json.load(sys.stdin)["Manifest"])["layers"]))')"
  cached="$(grep -c -E -e '--> Using cache' "$out/build-$target.log")"
  steps="$(grep -E 'STEP [0-9]+/[0-9]+:' "$out/build-$target.log" | grep -c -v -E 'STEP [0-9]+/[0-9]+: FROM ')"   # FROMs are never "cached"
  printf '| %s | %d s (%d of %d steps cached) | %s | %s |\n' "$image" "$took" "$cached" "$steps" "$size" "${id:0:12}" \
    >> "$out/summary.md"
  json="$json\"$target\": {\"image\": \"$image\", \"id\": \"$id\", \"digest\": \"$digest\", \"bytes\": $bytes,
    \"build_s\": $took, \"steps\": $steps, \"cached_steps\": $cached},"
done
printf '%s "base": {"image": "%s", "id": "%s", "import_s": %d}}\n' "$json" "$BASE" "$base_id" "$base_s" > "$out/images.json"
cat "$out/summary.md"
[ -z "$failed" ] || { say "FAILED:$failed (logs in $out)"; exit 1; }
say "built: $targets (base import ${base_s} s; $out/images.json)"
exit 0
}
