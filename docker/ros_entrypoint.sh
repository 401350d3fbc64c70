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
exec "$@"
