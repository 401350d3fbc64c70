# shellcheck shell=bash disable=SC2034  # sourced; the lists are read by name
# What the set-up installs from apt, for both supported systems side by side (review them
# together: a package added to one branch usually has a twin in the other), the tools it then
# relies on with the package each comes from, and the checks that say which package is missing.
# Sourced by scripts/setup.sh and scripts/fresh_machine.sh (its cache is keyed by this file's
# hash), never run.

# debian12: Debian 12's own ROS 1 packages (ros_comm 1.15, the Noetic line), under /usr.
# noetic:   Ubuntu 20.04 with ROS Noetic from packages.ros.org, under /opt/ros/noetic.
p5_branch() {
  local id="" ver=""
  if [ -r /etc/os-release ]; then
    id="$(. /etc/os-release && echo "${ID:-}")"; ver="$(. /etc/os-release && echo "${VERSION_ID:-}")"
  fi
  case "$id:$ver" in
    debian:12) echo debian12 ;;
    ubuntu:20.04) echo noetic ;;
    *) if [ -f /opt/ros/noetic/setup.bash ]; then echo noetic; else echo "unsupported:$id $ver"; fi ;;
  esac
}

# The build's compilers: catkin_make's CMake needs a C and a C++ compiler and make; the
# optimizer's solver compile calls gcc (src/paced5g_control/config/optimizer.yaml).
P5_APT_BUILD="gcc g++ make cmake"

P5_APT_debian12="$P5_APT_BUILD python3 python3-venv python3-pytest python3-yaml python3-numpy
  python3-matplotlib python3-cryptography python3-hypothesis catkin catkin-lint ros-core-dev
  ros-base-python-dev ros-message-generation ros-message-runtime python3-rospy python3-rostest
  python3-rosbag python3-roslaunch python3-rosmaster python3-rosnode python3-rostopic
  python3-rosservice rosout python3-std-msgs python3-geometry-msgs python3-nav-msgs
  python3-sensor-msgs libstd-msgs-dev libgeometry-msgs-dev libnav-msgs-dev python3-genpy
  python3-genmsg python3-rosdep2 python3-diagnostic-msgs python3-visualization-msgs python3-tf2-msgs
  iproute2"

P5_APT_noetic="$P5_APT_BUILD python3 python3-venv python3-pip python3-pytest python3-yaml
  python3-numpy python3-matplotlib python3-cryptography python3-hypothesis python3-catkin-lint
  ros-noetic-ros-base ros-noetic-rostest ros-noetic-rosbag ros-noetic-nav-msgs
  ros-noetic-geometry-msgs ros-noetic-std-msgs ros-noetic-diagnostic-msgs
  ros-noetic-visualization-msgs ros-noetic-tf2-msgs
  ros-noetic-message-generation ros-noetic-message-runtime python3-rosdep iproute2"

# Only for the test command's fresh-machine check (scripts/fresh_machine.sh) and its image step
# (docker/build.sh and tests/deploy/test_images.py: buildah, which brings crun): optional, each
# check skips itself when its tool is missing.
P5_APT_TESTS_debian12="mmdebstrap buildah"
P5_APT_TESTS_noetic="debootstrap"

# tool:package, checked before the steps that use them. "venv" stands for `python3 -m venv`, which
# on Debian and Ubuntu needs the pip wheel that python3-venv brings.
P5_TOOLS_debian12="python3:python3 venv:python3-venv cmake:cmake make:make gcc:gcc g++:g++
  catkin_make:catkin roscore:python3-roslaunch rostest:python3-rostest"
P5_TOOLS_noetic="python3:python3 venv:python3-venv cmake:cmake make:make gcc:gcc g++:g++
  catkin_make:ros-noetic-catkin roscore:ros-noetic-roslaunch rostest:ros-noetic-rostest"

p5_msg() { printf 'setup.sh: %s\n' "$*" >&2; }

# The packages among "$@" that dpkg does not list as installed.
p5_missing_packages() {
  local p out=""
  for p in "$@"; do   # no `| grep -q`: under pipefail its early exit fails the producer
    case "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)" in *"install ok installed"*) ;; *) out="$out $p" ;; esac
  done
  printf '%s' "${out# }"
}

# The packages among "$@" that apt has no candidate for (not in the configured sources, no
# package lists yet, or pinned away).
p5_uninstallable() {
  local p out=""
  for p in "$@"; do
    case "$(apt-cache policy "$p" 2>/dev/null)" in *"Candidate: "[!\(]*) ;; *) out="$out $p" ;; esac
  done
  printf '%s' "${out# }"
}

# apt-get install "$@" as root (sudo when needed), or say exactly what is missing and why it
# could not be installed. Returns 1 in that case.
p5_apt_install() {
  local sudo="" why=""
  if [ "$(id -u)" -ne 0 ]; then
    if ! command -v sudo >/dev/null 2>&1; then
      why="not root and no sudo"
    else
      sudo="sudo"; [ -t 0 ] || sudo="sudo -n"
    fi
  fi
  if [ -z "$why" ]; then
    $sudo apt-get update -qq || p5_msg "apt-get update failed (no network, or no mirror?); trying the package lists present"
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "$@" && return 0
    local none; none="$(p5_uninstallable "$@")"
    if [ -n "$none" ]; then
      why="apt has no installation candidate for: $none (no network, not in this system's apt sources, or pinned away)"
    else
      why="apt-get install failed (its output is above)"
    fi
  fi
  p5_msg "missing packages: $*"
  p5_msg "cannot install them: $why"
  p5_msg "install them as root, then run this again: apt-get install $*"
  return 1
}

# Check that each tool of the "tool:package" words exists; name the package of each that does not.
p5_require_tools() {
  local tp tool pkg missing="" pkgs=""
  for tp in "$@"; do
    tool="${tp%%:*}"; pkg="${tp#*:}"
    if [ "$tool" = venv ]; then
      /usr/bin/python3 -c 'import ensurepip, glob, sys; sys.exit(not glob.glob("/usr/share/python-wheels/pip-*.whl"))' \
        >/dev/null 2>&1 && continue
    else
      command -v "$tool" >/dev/null 2>&1 && continue
    fi
    missing="$missing $tool (package $pkg)"; pkgs="$pkgs $pkg"
  done
  [ -z "$missing" ] && return 0
  p5_msg "missing tools:$missing"
  p5_msg "install them as root, then run this again: apt-get install${pkgs}"
  return 1
}
