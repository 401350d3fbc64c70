#!/usr/bin/env bash
# Idempotent set-up: apt packages, the venv, catkin_make. A second run skips what is done.
# Usage: scripts/setup.sh [--tests]   (then: source scripts/env.sh)
#   --tests: also the test command's optional tools (the fresh-machine check's mmdebstrap)
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"

. "$PACED5G_ROOT/scripts/packages.sh"

tests=0
for arg in "$@"; do
  case "$arg" in
    --tests) tests=1 ;;   # also what the test command's fresh-machine check uses (optional)
    *) echo "usage: scripts/setup.sh [--tests]" >&2; exit 2 ;;
  esac
done

branch="$(p5_branch)"
case "$branch" in
  debian12|noetic) ;;
  *) p5_msg "unsupported system (${branch#unsupported:}): Debian 12 or Ubuntu 20.04 with ROS Noetic"; exit 1 ;;
esac
command -v dpkg-query >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 \
  || { p5_msg "no dpkg-query/apt-get: this is not a Debian or Ubuntu system"; exit 1; }
pkgs_var="P5_APT_$branch"; tools_var="P5_TOOLS_$branch"; tests_var="P5_APT_TESTS_$branch"
# shellcheck disable=SC2086  # the lists are words
missing="$(p5_missing_packages ${!pkgs_var})"
if [ -n "$missing" ]; then
  log "apt: installing $missing"
  # shellcheck disable=SC2086
  p5_apt_install $missing || exit 1
else
  log "apt: all packages present ($branch)"
fi
if [ "$tests" = 1 ]; then
  # shellcheck disable=SC2086
  missing="$(p5_missing_packages ${!tests_var})"
  if [ -n "$missing" ]; then
    log "apt (tests): installing $missing"
    # shellcheck disable=SC2086
    p5_apt_install $missing || log "apt (tests): $missing not installed: the fresh-machine check and the image step will skip themselves"
  fi
fi
# shellcheck disable=SC2086
p5_require_tools ${!tools_var} || exit 1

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
    >"$PACED5G_STATE/pip.log" 2>&1 || { cat "$PACED5G_STATE/pip.log"
      p5_msg "pip could not install requirements.txt (above: why). No network? Behind a TLS-inspecting proxy, pip needs its CA: PIP_CERT=/etc/ssl/certs/ca-certificates.crt"
      exit 1; }
  echo "$req_sum" > "$PACED5G_VENV/.requirements.sha256"
else
  log "venv: requirements up to date"
fi

# catkin_make is incremental; skip even its configure step when no file under src/ changed and
# none came or went (the stamp holds the list's hash). Python's bytecode caches, written there by
# any import, do not count, nor do the directories whose times they change.
stamp="$PACED5G_BUILD/.paced5g-build.stamp"
src_files() { find "$PACED5G_ROOT/src" -name __pycache__ -prune -o ! -type d "$@" -print; }
src_list="$(src_files | sort | sha256sum | cut -d' ' -f1)"
if [ -f "$stamp" ] && [ -f "$PACED5G_DEVEL/setup.bash" ] && [ "$(cat "$stamp")" = "$src_list" ] \
   && [ ! "$PACED5G_ROOT/scripts/setup.sh" -nt "$stamp" ] && [ -z "$(src_files -newer "$stamp" | head -1)" ]; then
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
  src_files | sort | sha256sum | cut -d' ' -f1 > "$stamp"   # after the build: catkin adds src/CMakeLists.txt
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
