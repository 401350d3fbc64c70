# Source this to work in the workspace: ROS, the venv and the devel space.
#   source scripts/env.sh
_p5_here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
. "$_p5_here/common.sh"
[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
. "$PACED5G_VENV/bin/activate"
. "$PACED5G_DEVEL/setup.bash"
unset _p5_here
