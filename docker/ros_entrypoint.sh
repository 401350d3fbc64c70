#!/bin/bash
# The standard ROS image entrypoint, for this workspace: source ROS (when it lives in
# /opt/ros, as on ros:noetic-*; Debian's ROS is in /usr and needs nothing) and then the
# PACED-5G overlay (the image's install space), then run the command.
set -e
if [ -f "/opt/ros/${ROS_DISTRO:-noetic}/setup.bash" ]; then
  # shellcheck disable=SC1090
  source "/opt/ros/${ROS_DISTRO:-noetic}/setup.bash"
fi
# shellcheck disable=SC1090,SC1091
source "${PACED5G_OVERLAY:-/opt/paced5g/install}/setup.bash"
# /opt/ros/noetic/setup.bash sets ROS_PACKAGE_PATH (its ros_environment hook); Debian's ROS has no
# such file and the install space sets none, so roslaunch found no package of the overlay
# (`roslaunch paced5g_sim onboard.launch`, the onboard image's CMD; tests/deploy/test_images.py).
[ -n "${ROS_PACKAGE_PATH:-}" ] || export ROS_PACKAGE_PATH="${PACED5G_OVERLAY:-/opt/paced5g/install}/share"
exec "$@"
