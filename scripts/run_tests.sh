#!/usr/bin/env bash
# Every test: linters, ROS-free unit tests (system Python and Python 3.8), rostest integration
# tests. Does its own set-up. Exits non-zero on any failure and when no test ran.
# Usage: scripts/run_tests.sh [--unit]   (--unit: skip the rostest integration tests, the
#   fresh-machine check and the image step; PACED5G_FRESH_MACHINE=0 skips only the fresh-machine
#   check, PACED5G_IMAGES=0 only the image step)
set -uo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
"$PACED5G_ROOT/scripts/setup.sh" --tests || exit 1
set +u; . "$PACED5G_ROOT/scripts/env.sh"; set -u
cd "$PACED5G_ROOT"

RESULTS="${PACED5G_RESULTS:-$PACED5G_ROOT/results/tests}"
rm -rf "$RESULTS"; mkdir -p "$RESULTS"
status=0
step() { log "== $*"; }
fail() { log "FAILED: $*"; status=1; }

NODE_SCRIPTS=$(find src -path '*/nodes/*' -type f -perm -u+x | sort)

step "ruff (target py38)"
ruff check --quiet . $NODE_SCRIPTS || fail ruff
step "vermin (nothing newer than Python 3.8)"
vermin -q -t=3.8- --violations --eval-annotations --no-tips --exclude-regex '(^|/)(build|devel|\.venv[0-9]*)/' src scripts $NODE_SCRIPTS || fail vermin
step "catkin_lint"
catkin_lint -W2 --strict -q src || fail catkin_lint

step "unit tests (pytest, $(python --version))"
python -m pytest -q --junitxml="$RESULTS/pytest/unit.xml" || fail "unit tests"

PY38="$(ls -d /root/.pyenv/versions/3.8*/bin/python3.8 2>/dev/null | head -1)"
[ -n "$PY38" ] || PY38="$(command -v python3.8 || true)"
if [ -n "$PY38" ] && "$PY38" -c 'import sys' 2>/dev/null; then
  step "ROS-free unit tests under $("$PY38" --version)"
  V38="$PACED5G_ROOT/.venv38"
  [ -x "$V38/bin/python" ] || "$PY38" -m venv "$V38"
  req_sum="$(sha256sum requirements-py38.txt | cut -d' ' -f1)"
  if [ "$(cat "$V38/.requirements.sha256" 2>/dev/null)" != "$req_sum" ]; then
    "$V38/bin/pip" install -q --disable-pip-version-check -r requirements-py38.txt >"$PACED5G_STATE/pip38.log" 2>&1 \
      && echo "$req_sum" > "$V38/.requirements.sha256" || { cat "$PACED5G_STATE/pip38.log"; fail "py3.8 venv"; }
  fi
  # No ROS on this path: tests that need rospy/genpy skip themselves (pytest.importorskip).
  (unset PYTHONPATH ROS_PACKAGE_PATH CMAKE_PREFIX_PATH
   export PYTHONPATH="$(ls -d src/*/src | tr '\n' ':')"
   "$V38/bin/python" -m pytest -q --junitxml="$RESULTS/pytest38/unit.xml") || fail "py3.8 unit tests"
else
  log "no python3.8 on this machine: the Python 3.8 run is skipped (ruff and vermin still check py38)"
fi

if [ "${1:-}" != "--unit" ]; then
  step "rostest integration tests"
  rm -rf "$PACED5G_BUILD/test_results"
  # the test nodes' own output (a traceback in setUpClass leaves no test case to report it) is
  # kept with the results
  export ROS_LOG_DIR="$RESULTS/ros_log"
  cmake --build "$PACED5G_BUILD" --target run_tests -- -j1 > "$RESULTS/rostest.log" 2>&1 || fail "run_tests (see $RESULTS/rostest.log)"
  grep -E '^(\[ROSTEST\]|SUMMARY|  \* RESULT|  \* TESTS|\[Testcase)' "$RESULTS/rostest.log" | head -100
  if ! catkin_test_results "$PACED5G_BUILD/test_results"; then
    fail "catkin_test_results"
    for f in $(grep -l -E '^[A-Za-z.]*(Error|Exception)\b' "$ROS_LOG_DIR"/*/*-stdout.log 2>/dev/null); do
      log "-- the end of $f"; tail -n 15 "$f"
    done
  fi
  mkdir -p "$RESULTS/rostest" && cp -r "$PACED5G_BUILD/test_results/." "$RESULTS/rostest/" 2>/dev/null
fi

if [ "${1:-}" != "--unit" ] && [ "${PACED5G_FRESH_MACHINE:-1}" != 0 ]; then
  # a bare Debian 12 in a chroot: set-up, the unit tests and one rostest (issue #18; skips itself
  # where no chroot can be made, and says why)
  step "fresh machine (scripts/fresh_machine.sh)"
  bash scripts/fresh_machine.sh --results "$RESULTS/fresh_machine" || fail "fresh machine (see $RESULTS/fresh_machine)"
fi

if [ "${1:-}" != "--unit" ] && [ "${PACED5G_IMAGES:-1}" != 0 ]; then
  # the edge and onboard images built here with buildah from a locally made Debian 12 base, then
  # opened and run: their content, and the six edge pods from the edge image flying scenario 1
  # (issue #15; docker/README.md, "Build here"). Skipped, saying why, where buildah cannot build.
  step "images (docker/build.sh, tests/deploy/test_images.py)"
  mkdir -p "$RESULTS/images"
  bash docker/build.sh; st=$?
  cp "$PACED5G_STATE/images/"{summary.md,images.json,build-*.log} "$RESULTS/images/" 2>/dev/null
  if [ "$st" -eq 3 ]; then
    log "images: SKIPPED (docker/build.sh cannot build here: its reason is above)"
    printf '<?xml version="1.0"?>\n<testsuite name="images" tests="1"><testcase classname="images" name="build"><skipped message="docker/build.sh cannot build here"/></testcase></testsuite>\n' \
      > "$RESULTS/images/images_build.xml"
  elif [ "$st" -ne 0 ]; then
    fail "image build (see $RESULTS/images/build-*.log)"
  else
    PACED5G_IMAGE_TESTS=1 python -m pytest -q tests/deploy/test_images.py --junitxml="$RESULTS/images/test_images.xml" \
      || fail "image tests"
    cp "$PACED5G_STATE/images/flight.json" "$RESULTS/images/" 2>/dev/null
  fi
fi

step "summary"
python scripts/summarize_tests.py "$RESULTS" || status=1
exit $status
