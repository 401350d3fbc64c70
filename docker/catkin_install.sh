#!/bin/bash
# Image build step: catkin_make the listed packages into an install space (no devel, no tests).
#   catkin_install.sh "pkg_a;pkg_b"
# Paths default to the image's and can be moved (the deploy tests build into a temp dir):
#   PACED5G_WS (/ws, holds src/), PACED5G_BUILD_DIR ($PACED5G_WS/build),
#   PACED5G_PREFIX (/opt/paced5g/install), PACED5G_PYTHON (/opt/paced5g/venv/bin/python).
set -euo pipefail
pkgs="${1:?usage: catkin_install.sh 'pkg_a;pkg_b'}"
ws="${PACED5G_WS:-/ws}"
build="${PACED5G_BUILD_DIR:-$ws/build}"
set +u
# shellcheck disable=SC1091
[ ! -f /opt/ros/noetic/setup.bash ] || source /opt/ros/noetic/setup.bash
set -u
catkin_make -C "$ws" --build "$build" install \
  -DCATKIN_WHITELIST_PACKAGES="$pkgs" -DCATKIN_DEVEL_PREFIX="$build/devel" \
  -DCMAKE_INSTALL_PREFIX="${PACED5G_PREFIX:-/opt/paced5g/install}" \
  -DPYTHON_EXECUTABLE="${PACED5G_PYTHON:-/opt/paced5g/venv/bin/python}" \
  -DCMAKE_BUILD_TYPE=Release -DCATKIN_ENABLE_TESTING=OFF
[ -n "${PACED5G_BUILD_DIR:-}" ] || rm -rf "$build"
