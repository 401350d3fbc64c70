#!/bin/bash
# Real-flight set-up of the drone's PC (README "Real flights"): the workspace, the pinned sources of
# catkin_ws.repos with their submodules, their system packages, their build, and cflib.
#   scripts/real_flight_setup.sh           run the steps, stop at the first that fails
#   scripts/real_flight_setup.sh --print   print them only (the README lists the same lines; a test checks)
# Needs the network (GitHub, rosdep's sources, PyPI); a second run re-checks out the same commits.
# Before the first run on Ubuntu 20.04: sudo rosdep init && rosdep update (README).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

STEPS=(
  "scripts/setup.sh"
  "source scripts/env.sh"
  "vcs import --recursive src < catkin_ws.repos"
  "rosdep install --from-paths src --ignore-src -y"
  "scripts/setup.sh"
  "pip install -r requirements-onboard.txt"
)

if [ "${1:-}" = "--print" ]; then
  printf '%s\n' "${STEPS[@]}"
  exit 0
fi
[ $# -eq 0 ] || { echo "usage: scripts/real_flight_setup.sh [--print]" >&2; exit 2; }
for step in "${STEPS[@]}"; do
  echo "== $step"
  # env.sh reads unset variables; the steps run in this shell so that its PATH (the venv: vcs, pip) holds
  set +u
  eval "$step"
  set -u
done
echo "== done: roslaunch paced5g_sim onboard.launch driver:=cflib ... (README \"Real flights\")"
