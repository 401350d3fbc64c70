#!/usr/bin/env bash
# Idempotent set-up: apt packages, the venv, catkin_make. A second run skips what is done.
# Usage: scripts/setup.sh            (then: source scripts/env.sh)
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"

if [ -f /opt/ros/noetic/setup.bash ]; then
  # Ubuntu 20.04 with ROS Noetic from packages.ros.org
  APT_PKGS="python3-venv python3-pip python3-pytest python3-yaml python3-numpy python3-matplotlib
    python3-cryptography python3-hypothesis python3-catkin-lint ros-noetic-ros-base
    ros-noetic-rostest ros-noetic-rosbag ros-noetic-nav-msgs ros-noetic-geometry-msgs
    ros-noetic-std-msgs ros-noetic-diagnostic-msgs ros-noetic-message-generation ros-noetic-message-runtime
    python3-rosdep iproute2"
else
  # Debian 12: Debian's own ROS 1 packages (ros_comm 1.15, the Noetic line), under /usr
  APT_PKGS="python3-venv python3-pytest python3-yaml python3-numpy python3-matplotlib
    python3-cryptography python3-hypothesis catkin catkin-lint ros-core-dev ros-base-python-dev
    ros-message-generation ros-message-runtime python3-rospy python3-rostest python3-rosbag
    python3-roslaunch python3-rosmaster python3-rosnode python3-rostopic python3-rosservice
    rosout python3-std-msgs python3-geometry-msgs python3-nav-msgs python3-sensor-msgs
    libstd-msgs-dev libgeometry-msgs-dev libnav-msgs-dev python3-genpy python3-genmsg python3-rosdep2
    python3-diagnostic-msgs iproute2"
fi

missing=""
for p in $APT_PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  log "apt: installing$missing"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
else
  log "apt: all packages present"
fi

# The venv sees the system's ROS modules; PyPI packages go into it (docs/sources.md#ros-on-debian: the machine's
# default python3 may be a pyenv one that cannot import rospy).
SYS_PY=/usr/bin/python3
if [ ! -x "$PACED5G_VENV/bin/python" ]; then
  log "venv: creating $PACED5G_VENV"
  "$SYS_PY" -m venv --system-site-packages "$PACED5G_VENV"
fi
req_sum="$(sha256sum "$PACED5G_ROOT/requirements.txt" | cut -d' ' -f1)"
if [ "$(cat "$PACED5G_VENV/.requirements.sha256" 2>/dev/null)" != "$req_sum" ]; then
  log "venv: installing requirements.txt"
  "$PACED5G_VENV/bin/pip" install -q --disable-pip-version-check -r "$PACED5G_ROOT/requirements.txt" \
    >"$PACED5G_STATE/pip.log" 2>&1 || { cat "$PACED5G_STATE/pip.log"; exit 1; }
  echo "$req_sum" > "$PACED5G_VENV/.requirements.sha256"
else
  log "venv: requirements up to date"
fi

# catkin_make is incremental; skip even its configure step when no file under src/ changed.
stamp="$PACED5G_BUILD/.paced5g-build.stamp"
if [ -f "$stamp" ] && [ -f "$PACED5G_DEVEL/setup.bash" ] \
   && [ -z "$(find "$PACED5G_ROOT/src" "$PACED5G_ROOT/scripts/setup.sh" -newer "$stamp" -print -quit)" ]; then
  log "catkin: nothing changed since the last build"
else
  log "catkin: building"
  (
    set +u
    # catkin caches the environment that devel/setup.sh adds (run_tests uses it) as the difference
    # to the environment it was configured in: from a shell that already sourced scripts/env.sh
    # that difference is empty. Build from an environment without this workspace's devel space.
    for var in PYTHONPATH CMAKE_PREFIX_PATH ROS_PACKAGE_PATH LD_LIBRARY_PATH PKG_CONFIG_PATH; do
      kept="$(printf '%s' "${!var:-}" | tr ':' '\n' | { grep -v -F "$PACED5G_DEVEL" || true; } | paste -sd: -)"
      if [ -n "$kept" ]; then export "$var=$kept"; else unset "$var"; fi
    done
    [ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
    . "$PACED5G_VENV/bin/activate"
    cd "$PACED5G_ROOT"
    # On a fresh build dir the first configure caches an environment (used by run_tests) from
    # before devel/ existed, without its Python path; a forced second configure caches the right
    # one (also when an earlier build cached a wrong one).
    passes="once"
    grep -qs "$PACED5G_DEVEL/lib/python3/dist-packages" "$PACED5G_BUILD/catkin_generated/setup_cached.sh" \
      || passes="once --force-cmake"
    for pass in $passes; do
      [ "$pass" = once ] && pass=""
      catkin_make $pass -DPYTHON_EXECUTABLE="$PACED5G_VENV/bin/python" -DCMAKE_BUILD_TYPE=Release \
        -DCATKIN_DEVEL_PREFIX="$PACED5G_DEVEL" --build "$PACED5G_BUILD" >"$PACED5G_STATE/catkin_make.log" 2>&1 \
        || { tail -40 "$PACED5G_STATE/catkin_make.log"; exit 1; }
    done
    grep -q "$PACED5G_DEVEL/lib/python3/dist-packages" "$PACED5G_BUILD/catkin_generated/setup_cached.sh" \
      || { echo "catkin: devel Python path missing from the cached test environment" >&2; exit 1; }
  )
  touch "$stamp"
fi
# The optimizer's generated solver, compiled once (a minute of gcc at most) so that no node
# start and no test pays for it; a hit takes a fraction of a second.
(
  set +u
  . "$PACED5G_ROOT/scripts/env.sh"
  cfg="$PACED5G_ROOT/src/paced5g_control/config"
  python -m paced5g_control.solver_build --build "${PACED5G_SOLVER_CACHE:-$PACED5G_STATE/solver_cache}" \
    "$cfg/model.yaml" "$cfg/nmpc.yaml" "$cfg/optimizer.yaml" >"$PACED5G_STATE/solver_cache.log" 2>&1 \
    || { cat "$PACED5G_STATE/solver_cache.log"; exit 1; }
  log "solver: $(tail -1 "$PACED5G_STATE/solver_cache.log")"
)
log "ready: source scripts/env.sh"
