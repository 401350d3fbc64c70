#!/bin/bash
# One container of an image pod (tests/deploy/images.py), run the way a container runtime would
# run it, for hosts where crun cannot start containers (docker/README.md, "Build here"): the
# image's root file system (a buildah mount), read-only when the manifest asks, with /proc, /dev,
# the pod network namespace's /etc/hosts and resolv.conf, and the pod's volumes bind-mounted at
# their mountPaths; then the manifest's user, groups and capabilities (setpriv, the image's own),
# the image's working directory, and the container's command.
# Runs as root under `ip netns exec`, whose private mount namespace (slave of the host's) holds
# every mount made here: they end with the process, and nothing reaches the host's.
#   image_pod.sh --root DIR --mnt DIR --user UID:GID [--groups G,G] [--caps CAP,CAP] [--ro]
#                [--workdir DIR] [--bind SRC:DST[:ro]]... -- COMMAND [ARGS...]
set -euo pipefail
root="" mnt="" user="" groups="" caps="" ro=0 workdir=/ binds=()
while [ $# -gt 0 ]; do
  case "$1" in
    --root) root="$2"; shift 2 ;;
    --mnt) mnt="$2"; shift 2 ;;
    --user) user="$2"; shift 2 ;;
    --groups) groups="$2"; shift 2 ;;
    --caps) caps="$2"; shift 2 ;;
    --ro) ro=1; shift ;;
    --workdir) workdir="$2"; shift 2 ;;
    --bind) binds+=("$2"); shift 2 ;;
    --) shift; break ;;
    *) echo "image_pod.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
[ -n "$root" ] && [ -n "$mnt" ] && [ -n "$user" ] && [ $# -ge 1 ] || { echo "image_pod.sh: --root, --mnt, --user and a command" >&2; exit 2; }

mkdir -p "$mnt"
mount --bind "$root" "$mnt"
[ "$ro" = 0 ] || mount -o remount,bind,ro "$mnt"
mount -t proc proc "$mnt/proc"
mount --rbind /dev "$mnt/dev"
mount --bind /etc/hosts "$mnt/etc/hosts"
mount --bind /etc/resolv.conf "$mnt/etc/resolv.conf"
for b in "${binds[@]+"${binds[@]}"}"; do
  IFS=: read -r src dst mode <<< "$b"
  mount --bind "$src" "$mnt$dst"
  [ "${mode:-}" != ro ] || mount -o remount,bind,ro "$mnt$dst"
done

capset="-all"
for c in ${caps//,/ }; do capset="$capset,+${c,,}"; done
grp=(--clear-groups)
[ -z "$groups" ] || grp=(--groups="$groups")
exec chroot "$mnt" /usr/bin/setpriv --reuid="${user%%:*}" --regid="${user##*:}" "${grp[@]}" \
  --inh-caps="$capset" --ambient-caps="$capset" --bounding-set="$capset" --no-new-privs \
  /usr/bin/env --chdir="$workdir" "$@"
