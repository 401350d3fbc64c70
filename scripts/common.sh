# Shared by the scripts: paths and a logger. Sourced, never run.
_p5_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ -n "${PACED5G_ROOT:-}" ] && [ "$PACED5G_ROOT" != "$_p5_root" ]; then
  # This shell sourced another checkout's scripts/env.sh: its venv, build and devel space are not
  # ours (building this checkout's src/ into them, and testing with its packages on the path, is
  # what happened otherwise). Drop its paths from the search paths, keep everything else.
  for _p5_var in PATH PYTHONPATH CMAKE_PREFIX_PATH ROS_PACKAGE_PATH LD_LIBRARY_PATH PKG_CONFIG_PATH; do
    _p5_kept="$(printf '%s' "${!_p5_var:-}" | tr ':' '\n' | while IFS= read -r _p5_e || [ -n "$_p5_e" ]; do
      case "$_p5_e" in
        "$PACED5G_ROOT"|"$PACED5G_ROOT"/*) ;;
        "${PACED5G_VENV:-$PACED5G_ROOT}"|"${PACED5G_VENV:-$PACED5G_ROOT}"/*) ;;
        "${PACED5G_DEVEL:-$PACED5G_ROOT}"|"${PACED5G_DEVEL:-$PACED5G_ROOT}"/*) ;;
        *) printf '%s\n' "$_p5_e" ;;
      esac
    done | paste -sd: -)"
    if [ -n "$_p5_kept" ]; then export "$_p5_var=$_p5_kept"; else unset "$_p5_var"; fi
  done
  [ "${VIRTUAL_ENV:-}" = "${PACED5G_VENV:-}" ] && unset VIRTUAL_ENV
  unset PACED5G_VENV PACED5G_BUILD PACED5G_DEVEL PACED5G_STATE _p5_var _p5_kept _p5_e
fi
PACED5G_ROOT="$_p5_root"
unset _p5_root
PACED5G_VENV="${PACED5G_VENV:-$PACED5G_ROOT/.venv}"
PACED5G_BUILD="${PACED5G_BUILD:-$PACED5G_ROOT/build}"
PACED5G_DEVEL="${PACED5G_DEVEL:-$PACED5G_ROOT/devel}"
PACED5G_STATE="$PACED5G_ROOT/.paced5g"
export PACED5G_ROOT PACED5G_VENV PACED5G_BUILD PACED5G_DEVEL PACED5G_STATE
mkdir -p "$PACED5G_STATE"

log() { printf '[paced5g %s] %s\n' "$(date +%H:%M:%S)" "$*" >&2; }
