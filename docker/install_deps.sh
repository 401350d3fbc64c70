#!/bin/bash
# Image build step: install the system dependencies of the catkin packages found under PATHs,
# resolved by rosdep from their package.xml files, plus a few rosdep keys that no package.xml
# names but the pods run (roscore, rosparam). Two bases, one procedure:
#   ros:noetic-* (Ubuntu 20.04)  rosdep's default sources, ROS from /opt/ros/noetic
#   debian:bookworm              Debian's own ROS 1 packages: python3-rosdep2 ships their rosdep
#                                map (debian.yaml); docker/rosdep/ adds the python3-* keys and an
#                                empty rosdistro index, so resolution needs no network at all.
#   paced5g-install-deps [--simulate] [--skip-keys "KEY..."] build|exec PATH...
# build: build, buildtool and exec dependencies (for catkin_make); exec: run-time only.
# --simulate: print what would be installed and change nothing (the deploy tests use it).
# --skip-keys: rosdep keys of those packages not to install (the onboard image: the test bench's).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROSDEP_DIR="${PACED5G_ROSDEP_DIR:-$HERE/rosdep}"
# Keys the pods need that no package.xml lists: roscore (roslaunch, rosmaster, rosout) and the
# rosparam CLI used by paced5g-pod.
EXTRA_KEYS="roslaunch rosmaster rosout rosparam"

simulate=""
skip=()
while [ $# -gt 0 ]; do
  case "$1" in
    --simulate) simulate=1; shift ;;
    --skip-keys) skip=(--skip-keys "${2:?--skip-keys needs a list}"); shift 2 ;;
    *) break ;;
  esac
done
mode="${1:?usage: paced5g-install-deps [--simulate] [--skip-keys \"KEY...\"] build|exec PATH...}"; shift
[ $# -ge 1 ] || { echo "paced5g-install-deps: no PATH given" >&2; exit 2; }
case "$mode" in
  build) types=(--dependency-types buildtool --dependency-types build --dependency-types build_export
                --dependency-types buildtool_export --dependency-types exec) ;;
  exec) types=(--dependency-types exec) ;;
  *) echo "paced5g-install-deps: mode must be build or exec" >&2; exit 2 ;;
esac

apt_install() {
  if [ -n "$simulate" ]; then printf 'apt-get install %s\n' "$*"; return; fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@"
}

[ -n "$simulate" ] || apt-get update -qq
if [ -f /opt/ros/noetic/setup.sh ]; then
  distro=(--rosdistro noetic)
  [ -n "$simulate" ] || rosdep update --rosdistro noetic
else
  # Debian: only Debian's map and ours, never the network (a private ROS_HOME when simulating).
  command -v rosdep >/dev/null || apt_install python3-rosdep2
  export ROSDEP_SOURCE_PATH="${ROSDEP_SOURCE_PATH:-/etc/ros/rosdep/sources.list.d}"
  export ROSDISTRO_INDEX_URL="file://$ROSDEP_DIR/index-v4.yaml"
  if [ -n "$simulate" ]; then
    tmp="$(mktemp -d)"; trap 'rm -rf "$tmp"' EXIT
    export ROS_HOME="$tmp" ROSDEP_SOURCE_PATH="$tmp/sources.list.d"
    mkdir -p "$ROSDEP_SOURCE_PATH"
  else
    rm -f "$ROSDEP_SOURCE_PATH/20-default.list"
  fi
  echo "yaml file:///usr/share/python3-rosdep2/debian.yaml debian" > "$ROSDEP_SOURCE_PATH/10-debian.list"
  echo "yaml file://$ROSDEP_DIR/paced5g.yaml debian" > "$ROSDEP_SOURCE_PATH/15-paced5g.list"
  rosdep update >/dev/null
  distro=(--rosdistro debian)
fi

sim_flag=()
[ -z "$simulate" ] || sim_flag=(--simulate --reinstall)
rosdep install --from-paths "$@" --ignore-src -y "${distro[@]}" "${types[@]}" "${sim_flag[@]}" "${skip[@]}"
# shellcheck disable=SC2086
extra="$(rosdep resolve "${distro[@]}" $EXTRA_KEYS | grep -v '^#' | tr '\n' ' ')"
# python3-venv: the image's venv (PyPI pins over the system's ROS, as scripts/setup.sh does).
apt_install $extra python3-venv python3-pip
[ -n "$simulate" ] || rm -rf /var/lib/apt/lists/*
