#!/usr/bin/env bash
# The fresh-machine check (issue #18): what a new user gets on a bare Debian 12. A minbase root
# file system with git (mmdebstrap, or debootstrap), cached outside the checkout, receives a clean
# clone of this checkout (HEAD: never build/, devel/, .venv; --worktree adds uncommitted work);
# then, as root in a chroot whose
# /etc/hosts names only localhost and whose hostname resolves nowhere, scripts/setup.sh runs
# (twice: the second must skip everything), then the unit tests and one rostest, both in a
# network namespace with loopback only (nothing may download at run time).
#
# From the host it takes only the trust store (extra CAs, the CA bundle: a TLS-inspecting proxy),
# the proxy settings (environment, apt's) and the resolver (/etc/resolv.conf, to reach the
# mirror); nothing else. apt inside works on the chroot's own dpkg database, never the host's.
# Mounts live in a private mount namespace (gone with it) and are unmounted on every exit.
#
# Usage: scripts/fresh_machine.sh [--suite bookworm|focal] [--without PKG]... [--worktree PATHSPEC]...
#                                 [--no-rostest] [--keep] [--base-only] [--results DIR (default results/fresh_machine)]
#   --worktree P   also copy the working tree's uncommitted state of the paths P (tracked and new
#                  unignored files, deletions too; "." for all) over the clone: a change not yet committed
#   --without PKG  make PKG uninstallable in the chroot (an apt pin): setup.sh must fail naming it
#   --keep         keep the run's root file system (its path is printed)
#   --base-only    only make (or find) the cached bare root file system and print its tar's path
#                  (docker/build.sh imports it as the images' debian:bookworm base)
# Environment: PACED5G_FRESH_CACHE (default /var/cache/paced5g/fresh-SUITE),
#   PACED5G_FRESH_MIRROR (bookworm: http://deb.debian.org/debian; focal: http://archive.ubuntu.com/ubuntu),
#   PACED5G_FRESH_ROS_KEYRING (focal: the keyring of packages.ros.org, default
#   /usr/share/keyrings/ros-archive-keyring.gpg). Exit: 0 passed or skipped (the reason is
#   printed, and written as a skipped case to --results), 1 failed.
set -uo pipefail
. "$(dirname "${BASH_SOURCE[0]}")/common.sh"
# One brace group, read whole before it runs: editing or pulling this file during a run (ten
# minutes) cannot change what the run does next.
{

worktree=()
suite=bookworm without="" rostest=1 keep=0 base_only=0 results="$PACED5G_ROOT/results/fresh_machine"
while [ $# -gt 0 ]; do
  case "$1" in
    --suite) suite="$2"; shift ;;
    --without) without="$without $2"; shift ;;
    --worktree) worktree+=("$2"); shift ;;
    --no-rostest) rostest=0 ;;
    --keep) keep=1 ;;
    --base-only) base_only=1 ;;
    --results) results="$2"; shift ;;
    *) sed -n '/^# Usage/,/^# Environment/p' "${BASH_SOURCE[0]}" >&2; exit 2 ;;
  esac
  shift
done

FRESH_HOST=paced5g-fresh
CHROOT_HOME=/root
CHECKOUT=$CHROOT_HOME/paced5g
LOCK=/tmp/paced5g_flight.lock
BRIEF='^(\[paced5g|setup\.sh:|E: )'   # the set-up's own lines and apt's errors

say() { log "fresh machine: $*"; }
junit_case() {   # name, then the inner XML of the case (empty: passed)
  [ -n "$results" ] || return 0
  mkdir -p "$results"
  printf '<?xml version="1.0"?>\n<testsuite name="fresh_machine" tests="1"><testcase classname="fresh_machine" name="%s">%s</testcase></testsuite>\n' \
    "$1" "$2" > "$results/fresh_machine_$1.xml"
}
skip() { say "SKIPPED: $*"; junit_case "$suite" "<skipped message=\"$(printf '%s' "$*" | tr -d '<>&"')\"/>"; exit 0; }

case "$suite" in
  bookworm)
    mirror="${PACED5G_FRESH_MIRROR:-http://deb.debian.org/debian}"
    security="${mirror%/debian}/debian-security"
    sources=("deb $mirror bookworm main" "deb $mirror bookworm-updates main" "deb $security bookworm-security main")
    keyring_opt=() ;;
  focal)
    mirror="${PACED5G_FRESH_MIRROR:-http://archive.ubuntu.com/ubuntu}"
    ros_keyring="${PACED5G_FRESH_ROS_KEYRING:-/usr/share/keyrings/ros-archive-keyring.gpg}"
    sources=("deb $mirror focal main universe" "deb $mirror focal-updates main universe"
             "deb [signed-by=$ros_keyring] http://packages.ros.org/ros/ubuntu focal main")
    keyring_opt=(--keyring=/usr/share/keyrings/ubuntu-archive-keyring.gpg) ;;
  *) echo "fresh_machine.sh: --suite bookworm or focal" >&2; exit 2 ;;
esac

[ -z "$results" ] || { mkdir -p "$results" && (cd "$results" && rm -f unit.xml fresh_machine_*.xml rostest-*.xml \
  rosunit-*.xml ./*.log base-packages.txt installed-packages.txt); }   # this run's results only

# --- can a chroot be made here?
[ "$(id -u)" -eq 0 ] || skip "not root (a chroot needs root)"
for t in unshare chroot mount umount tar sha256sum flock; do
  command -v "$t" >/dev/null 2>&1 || skip "no $t on this machine (util-linux/coreutils)"
done
if command -v mmdebstrap >/dev/null 2>&1; then maker=mmdebstrap
elif command -v debootstrap >/dev/null 2>&1; then maker=debootstrap
else skip "neither mmdebstrap nor debootstrap (apt-get install mmdebstrap; scripts/setup.sh --tests does)"; fi
[ "$suite" = focal ] && [ ! -f /usr/share/keyrings/ubuntu-archive-keyring.gpg ] && skip "no Ubuntu archive keyring at /usr/share/keyrings/ubuntu-archive-keyring.gpg (package ubuntu-keyring: every Ubuntu has it, Debian 12 has no such package)"
[ "$suite" = focal ] && [ ! -f "$ros_keyring" ] && skip "no packages.ros.org keyring at $ros_keyring"
for src in "${sources[@]}"; do
  url="$(printf '%s' "$src" | awk '{for (i = 2; i <= NF; i++) if ($i ~ /^https?:/) print $i}')"
  dist="$(printf '%s' "$src" | awk '{for (i = 2; i <= NF; i++) if ($i ~ /^https?:/) print $(i + 1)}')"
  /usr/bin/python3 - "$url/dists/$dist/Release" <<'EOF' || skip "the mirror $url is not reachable from here"
import sys, urllib.request
urllib.request.urlopen(urllib.request.Request(sys.argv[1], method="HEAD"), timeout=20)
EOF
done

# --- the cache: the bare root file system, keyed by its recipe (and rebuilt after 30 days, to
# follow the suite's updates); apt's downloaded .debs, keyed by the apt lists' hash; pip's cache.
cache="${PACED5G_FRESH_CACHE:-/var/cache/paced5g/fresh-$suite}"
mkdir -p "$cache" || skip "cannot create the cache $cache"
# one run at a time per cache: their apt runs would share the cached archives and apt's lock
exec 8>>"$cache/.run.lock"; flock 8
base_key="$(printf '%s\n' "$maker" "$suite" minbase git "${sources[@]}" | sha256sum | cut -c1-16)"
apt_key="$(sha256sum "$PACED5G_ROOT/scripts/packages.sh" | cut -c1-16)"
base="$cache/base-$base_key.tar"
debs="$cache/debs-$apt_key"
mkdir -p "$debs" "$cache/pip"
find "$cache" -maxdepth 1 \( -name 'base-*.tar' ! -name "base-$base_key.tar" -o -name 'debs-*' ! -name "debs-$apt_key" \) \
  -exec rm -rf {} +

declare -A took
t0=$SECONDS
if [ -f "$base" ] && [ -z "$(find "$base" -mtime +30)" ]; then
  say "bare $suite root file system: cached ($base)"
  took[base]="cached"
else
  say "bare $suite root file system: making it with $maker (minbase + git)"
  tmp="$cache/.base-$$.tar"
  if [ "$maker" = mmdebstrap ]; then
    mmdebstrap --quiet --variant=minbase --include=git "${keyring_opt[@]}" "$suite" "$tmp" "${sources[@]}" \
      > "$cache/make.log" 2>&1
  else
    d="$cache/.base-$$"
    debootstrap --variant=minbase --include=git "${keyring_opt[@]}" "$suite" "$d" "$mirror" > "$cache/make.log" 2>&1 \
      && printf '%s\n' "${sources[@]}" > "$d/etc/apt/sources.list" && tar -C "$d" -cf "$tmp" . ; st=$?
    rm -rf "$d"; [ "$st" -eq 0 ]
  fi || { tail -20 "$cache/make.log"; rm -f "$tmp"; say "FAILED: $maker could not make the root file system"; exit 1; }
  mv "$tmp" "$base"
  took[base]="$((SECONDS - t0)) s"
fi
[ "$base_only" = 0 ] || { echo "$base"; exit 0; }

# --- this run's root file system, with nothing from the host but the trust store, the proxy
# settings and the resolver.
run="$(mktemp -d /var/tmp/paced5g-fresh.XXXXXX)"
root="$run/root"
cleanup() {
  # the mounts were made in private mount namespaces that have ended; make sure none is left
  if findmnt -rn -o TARGET | grep -q -F "$run/"; then
    findmnt -rn -o TARGET | grep -F "$run/" | sort -r | xargs -r -n1 umount -l
  fi
  if findmnt -rn -o TARGET | grep -q -F "$run/"; then
    say "a mount under $run is still there: $run is left for you to look at"
  elif [ "$keep" = 1 ]; then say "kept the root file system: $root"
  else rm -rf --one-file-system "$run"; fi
}
trap cleanup EXIT
mkdir -p "$root"
tar -xf "$base" -C "$root"
printf '127.0.0.1\tlocalhost\n::1\t\tlocalhost ip6-localhost ip6-loopback\n' > "$root/etc/hosts"
echo "$FRESH_HOST" > "$root/etc/hostname"
cp -L /etc/resolv.conf "$root/etc/resolv.conf"
if compgen -G "/usr/local/share/ca-certificates/*" >/dev/null; then
  mkdir -p "$root/usr/local/share/ca-certificates"
  cp -rL /usr/local/share/ca-certificates/. "$root/usr/local/share/ca-certificates/"
fi
# The host's bundle as a plain file: the chroot's ca-certificates package (if any gets installed)
# rebuilds it from its own CAs plus the extra ones above.
if [ -f /etc/ssl/certs/ca-certificates.crt ]; then
  mkdir -p "$root/etc/ssl/certs"; cp -L /etc/ssl/certs/ca-certificates.crt "$root/etc/ssl/certs/"
fi
if [ "$suite" = focal ]; then   # the ROS source's signed-by keyring, inside too
  mkdir -p "$root$(dirname "$ros_keyring")"; cp -L "$ros_keyring" "$root$ros_keyring"
fi
chroot_env=(HOME="$CHROOT_HOME" PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 TERM=dumb)
for v in http_proxy https_proxy no_proxy all_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY ALL_PROXY; do
  [ -n "${!v:-}" ] && chroot_env+=("$v=${!v}")
done
apt-config dump 2>/dev/null | grep -i -E '^Acquire::(http|https|ftp)::Proxy' > "$root/etc/apt/apt.conf.d/99paced5g-host-proxy" || true
for p in $without; do
  printf 'Package: %s\nPin: version *\nPin-Priority: -1\n\n' "$p" >> "$root/etc/apt/preferences.d/paced5g-without"
  say "made $p uninstallable in the chroot (--without)"
done

# A clean clone of HEAD; with --worktree, the working tree's state of those paths over it, staged
# (the tests list the checkout with git ls-files).
git clone --quiet --no-hardlinks "$PACED5G_ROOT" "$root$CHECKOUT" || { say "FAILED: git clone"; exit 1; }
if [ "${#worktree[@]}" -gt 0 ]; then
  (cd "$PACED5G_ROOT" && git ls-files -z --cached --others --exclude-standard -- "${worktree[@]}" | xargs -0 -r sh -c \
     'for f; do { [ -e "$f" ] || [ -L "$f" ]; } && printf "%s\0" "$f"; done' sh | tar --null -T - -cf -) \
    | tar -xf - -C "$root$CHECKOUT"
  (cd "$PACED5G_ROOT" && git ls-files -z --deleted -- "${worktree[@]}") | (cd "$root$CHECKOUT" && xargs -0 -r rm -f)
  git -C "$root$CHECKOUT" add -A
  say "the working tree's state of: ${worktree[*]} ($(git -C "$root$CHECKOUT" diff --cached --name-only HEAD | wc -l) files differ from HEAD)"
fi
mkdir -p "$root$CHROOT_HOME/results"

# Run "$2" (a bash script) in the chroot, as root, in new mount and UTS namespaces (and a network
# namespace with loopback only when $1 is "lo"); its output goes to $run/$3.log, and to the
# terminal all of it, or with $4 = brief only the set-up's own lines (apt's are long).
in_chroot() {
  local net="$1" script="$2" name="$3" show="${4:-all}" ns=(--mount --uts --fork)
  [ "$net" = lo ] && ns+=(--net)
  unshare "${ns[@]}" -- bash -c '
    set -u
    root="$1" net="$2" debs="$3" pip="$4" host="$5"; shift 5
    umount_all() { umount -R "$root/proc" "$root/sys" "$root/dev" "$root/var/cache/apt/archives" "$root/root/.cache/pip" 2>/dev/null; true; }
    trap umount_all EXIT
    mount --make-rprivate / 2>/dev/null
    hostname "$host"
    [ "$net" = lo ] && ip link set lo up
    mkdir -p "$root/var/cache/apt/archives" "$root/root/.cache/pip"
    mount -t proc proc "$root/proc" && mount --rbind /sys "$root/sys" && mount --rbind /dev "$root/dev" \
      && mount --bind "$debs" "$root/var/cache/apt/archives" && mount --bind "$pip" "$root/root/.cache/pip" || exit 97
    chroot "$root" env -i "$@"
  ' fresh "$root" "$net" "$debs" "$cache/pip" "$FRESH_HOST" "${chroot_env[@]}" /bin/bash -c "$script" 2>&1 \
    | tee "$run/$name.log" | if [ "$show" = brief ]; then grep --line-buffered -E "$BRIEF"; else cat; fi
  return "${PIPESTATUS[0]}"
}

failed=""
dpkg_before="$(sha256sum /var/lib/dpkg/status | cut -d' ' -f1)"
in_chroot net "dpkg-query -W -f='\${Package}\n' | sort > $CHROOT_HOME/results/base-packages.txt" base-list >/dev/null

t0=$SECONDS
say "scripts/setup.sh in the chroot (apt, venv, pins, catkin_make, solver compile)"
in_chroot net "cd $CHECKOUT && scripts/setup.sh" setup brief; st=$?
took[setup]="$((SECONDS - t0)) s"
if [ "$st" -ne 0 ]; then
  failed="setup.sh (exit $st)"
  other="$(grep -v -E "$BRIEF" "$run/setup.log" | tail -n 25)"
  [ -z "$other" ] || { say "the end of the set-up's other output:"; printf '%s\n' "$other"; }
else
  t0=$SECONDS
  in_chroot net "cd $CHECKOUT && scripts/setup.sh 2>&1 | tee $CHROOT_HOME/results/setup-again.log" setup-again; st=$?
  took[setup_again]="$((SECONDS - t0)) s"
  if [ "$st" -ne 0 ]; then failed="setup.sh, second run (exit $st)"
  elif grep -q -E 'installing|creating|catkin: building' "$root$CHROOT_HOME/results/setup-again.log"; then
    failed="setup.sh's second run did work again (not idempotent)"
  fi
fi
in_chroot net "dpkg-query -W -f='\${Package}\n' | sort | comm -13 $CHROOT_HOME/results/base-packages.txt - \
  > $CHROOT_HOME/results/installed-packages.txt" installed-list >/dev/null
say "apt installed $(wc -l < "$root$CHROOT_HOME/results/installed-packages.txt") packages into the bare system \
($(grep -c -x -E 'gcc|g\+\+|make|cmake' "$root$CHROOT_HOME/results/installed-packages.txt") of gcc g++ make cmake among them)"

# The hostname must not resolve in there, or the check proves nothing about issue #18.
tests_pre="getent hosts \$(hostname) && { echo 'the hostname resolves in the chroot: the check is void'; exit 1; }
  cd $CHECKOUT && set +u && . scripts/env.sh && set -u && echo \"hostname \$(hostname) unresolvable; ROS_IP=\$ROS_IP\""
if [ -z "$failed" ]; then
  t0=$SECONDS
  say "unit tests in the chroot (loopback only)"
  in_chroot lo "set -u; $tests_pre && python -m pytest -q -p no:cacheprovider --junitxml=$CHROOT_HOME/results/unit.xml" unit \
    || failed="unit tests"
  took[unit]="$((SECONDS - t0)) s"
fi
# True when a process this one descends from holds $LOCK (the test command run under
# `flock /tmp/paced5g_flight.lock`): taking it again would wait for ourselves.
lock_is_ours() {
  local ino holders p="$$"
  ino="$(stat -c %i "$LOCK" 2>/dev/null)" || return 1
  holders=" $(awk -v ino=":$ino" '$2 == "FLOCK" && substr($6, length($6) - length(ino) + 1) == ino { print $5 }' \
    /proc/locks 2>/dev/null | tr '\n' ' ') "
  while [ -n "$p" ] && [ "$p" -gt 1 ]; do
    case "$holders" in *" $p "*) return 0 ;; esac
    p="$(awk '/^PPid:/ { print $2 }' "/proc/$p/status" 2>/dev/null)"
  done
  return 1
}
if [ -z "$failed" ] && [ "$rostest" = 1 ]; then
  rostest_cmd="set -u; $tests_pre && ROS_HOME=$CHROOT_HOME/results/ros rostest paced5g_tunnel tunnel.test"
  if lock_is_ours; then
    say "one rostest in the chroot (paced5g_tunnel tunnel.test, loopback only; $LOCK is already held by this run)"
    t0=$SECONDS; in_chroot lo "$rostest_cmd" rostest || failed="rostest"
  else
    say "one rostest in the chroot (paced5g_tunnel tunnel.test, loopback only; waiting for $LOCK)"
    exec 9>>"$LOCK"; flock 9
    t0=$SECONDS; in_chroot lo "$rostest_cmd" rostest || failed="rostest"
    flock -u 9; exec 9>&-
  fi
  took[rostest]="$((SECONDS - t0)) s"
fi
dpkg_after="$(sha256sum /var/lib/dpkg/status | cut -d' ' -f1)"

if [ -n "$results" ]; then
  mkdir -p "$results"
  cp "$root$CHROOT_HOME/results/"*.txt "$run"/*.log "$results/" 2>/dev/null
  [ -f "$root$CHROOT_HOME/results/unit.xml" ] && cp "$root$CHROOT_HOME/results/unit.xml" "$results/unit.xml"
  find "$root$CHROOT_HOME/results/ros" -name '*.xml' -exec cp {} "$results/" \; 2>/dev/null
fi
printf '\n| fresh %s (%s) | time |\n|---|---|\n' "$suite" "$maker"
for k in base setup setup_again unit rostest; do
  [ -n "${took[$k]:-}" ] && printf '| %s | %s |\n' "$k" "${took[$k]}"
done
[ "$dpkg_before" = "$dpkg_after" ] && say "the host's dpkg status is unchanged" \
  || say "note: the host's dpkg status changed during the run (another apt on the host? the chroot has its own)"
if [ -n "$failed" ]; then
  say "FAILED: $failed (logs: ${results:-$run})"
  junit_case "$suite" "<failure message=\"$(printf '%s' "$failed" | tr -d '<>&"')\"/>"
  exit 1
fi
say "passed"
junit_case "$suite" ""
exit 0
}
