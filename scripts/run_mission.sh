#!/usr/bin/env bash
# The main job: the full simulated mission (scenario 1 with and without the estimator,
# scenario 2), headless, ending with the path of a report. Does its own set-up.
# Usage: scripts/run_mission.sh [mission options, see: scripts/run_mission.sh --help]
set -euo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
"$PACED5G_ROOT/scripts/setup.sh"
set +u; . "$PACED5G_ROOT/scripts/env.sh"; set -u
exec python "$PACED5G_ROOT/scripts/mission.py" "$@"
