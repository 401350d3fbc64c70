#!/bin/bash
# One PACED-5G node alone in its pod: load its parameter files into the master, the way a
# launch file does at its root (<rosparam command="load">; the files are keyed by node name),
# then replace this shell with the node's executable.
#   paced5g-pod [--params FILE]... PACKAGE EXECUTABLE [NODE ARGS...]
# Run under ros_entrypoint.sh (ROS environment sourced, ROS_MASTER_URI set). The executable is
# looked up as lib/PACKAGE/EXECUTABLE in the workspaces of CMAKE_PREFIX_PATH: the install
# space in an image, a devel space in a checkout.
set -euo pipefail
usage() { echo "usage: paced5g-pod [--params FILE]... PACKAGE EXECUTABLE [ARGS...]" >&2; exit 2; }

params=()
while [ "${1:-}" = "--params" ]; do
  [ $# -ge 2 ] || usage
  params+=("$2")
  shift 2
done
[ $# -ge 2 ] || usage
pkg="$1" exe="$2"
shift 2

bin=""
IFS=: read -r -a prefixes <<< "${CMAKE_PREFIX_PATH:-}"
for prefix in "${prefixes[@]}"; do
  if [ -n "$prefix" ] && [ -x "$prefix/lib/$pkg/$exe" ]; then bin="$prefix/lib/$pkg/$exe"; break; fi
done
[ -n "$bin" ] || { echo "paced5g-pod: no lib/$pkg/$exe in CMAKE_PREFIX_PATH=${CMAKE_PREFIX_PATH:-}" >&2; exit 127; }

for f in "${params[@]+"${params[@]}"}"; do
  echo "paced5g-pod: rosparam load $f" >&2
  rosparam load "$f"
done
echo "paced5g-pod: exec $bin $*" >&2
exec "$bin" "$@"
