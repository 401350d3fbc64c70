# Shared by the scripts: paths and a logger. Sourced, never run.
PACED5G_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PACED5G_VENV="${PACED5G_VENV:-$PACED5G_ROOT/.venv}"
PACED5G_BUILD="${PACED5G_BUILD:-$PACED5G_ROOT/build}"
PACED5G_DEVEL="${PACED5G_DEVEL:-$PACED5G_ROOT/devel}"
PACED5G_STATE="$PACED5G_ROOT/.paced5g"
export PACED5G_ROOT PACED5G_VENV PACED5G_BUILD PACED5G_DEVEL PACED5G_STATE
mkdir -p "$PACED5G_STATE"

log() { printf '[paced5g %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }
