# Source this to work in the workspace: ROS, the venv and the devel space.
#   source scripts/env.sh
_p5_here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
. "$_p5_here/common.sh"
[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
. "$PACED5G_VENV/bin/activate"
. "$PACED5G_DEVEL/setup.bash"
unset _p5_here
# Runs on this one machine (the tests, the mission, a headless replay) must not depend on its
# hostname resolving: minimal containers and cloud images have no /etc/hosts entry for it, and
# ROS then advertises a name nobody can resolve ("Unable to contact my own server"). Loopback,
# unless the user chose an address (a node of this graph on another machine: README, set-up).
if [ -z "${ROS_IP:-}" ] && [ -z "${ROS_HOSTNAME:-}" ]; then
  unset ROS_HOSTNAME   # set but empty, rosgraph refuses it ("invalid ROS_HOSTNAME") and ignores ROS_IP
  export ROS_IP=127.0.0.1
fi
