"""bench_edge.py's eye on one edge graph: the nodes' 1 Hz counters, appended to a file.

rospy speaks to one master per process, so bench_edge.py starts one of these per graph (with
ROS_MASTER_URI set). It subscribes only to ``diagnostics`` (1 Hz DiagnosticArray: the mpc's
steps, commands, modes, deadline misses and optimizer failures, the other nodes' counters), so
it adds next to no load; each array becomes one JSON line ``{"t": monotonic, "status": {name:
{counter: value}}}``. Ends on SIGINT (the bench stops it with its group).

    ROS_MASTER_URI=http://127.0.0.1:PORT python src/paced5g_control/bench/edge_observer.py OUT.jsonl
"""
import json
import sys
import time

import rospy
from diagnostic_msgs.msg import DiagnosticArray

from paced5g_msgs import ros_diagnostics


def main(argv=None):
    out_path = (argv or sys.argv[1:])[0]
    rospy.init_node("edge_observer", anonymous=True)
    out = open(out_path, "a", buffering=1)

    def on_array(msg):
        status = {s.name: ros_diagnostics.status_values(s) for s in msg.status}
        out.write(json.dumps({"t": time.monotonic(), "status": status}) + "\n")

    rospy.Subscriber(ros_diagnostics.TOPIC, DiagnosticArray, on_array, queue_size=10)
    rospy.spin()
    out.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
