"""The one registry of what a simulated mission records, and in which graph (ROS-free).

The mission runner records these topics (absolute names) into ``edge.bag`` and ``onboard.bag``,
the report's bag reader accepts them by canonical name and message type, and the deployment
harness records the same lists; docs/interfaces.md ("What the mission records") describes them.
"""
import collections

# How a run's nav_msgs/Odometry twist is laid out (run.yaml ``odometry_twist``, written by the mission
# runner, read by the report): in child_frame_id, the body frame of the pose's orientation, as
# nav_msgs defines it (issue #14); or, in runs recorded before that, the world-frame velocity.
TWIST_BODY = "child_frame_id"
TWIST_WORLD = "world"
TWIST_LAYOUTS = (TWIST_BODY, TWIST_WORLD)

Topic = collections.namedtuple("Topic", "name types edge onboard")
Topic.__doc__ = ("A recorded topic: canonical name (no leading slash), accepted message types, "
                 "recorded in the edge graph, recorded in the onboard graph.")

RECORDED = (
    Topic("reference", ("paced5g_msgs/ReferenceHorizon",), True, False),
    Topic("uav/odometry", ("nav_msgs/Odometry",), True, True),
    Topic("obstacle/odometry", ("nav_msgs/Odometry",), True, True),
    Topic("cmd_stamped", ("paced5g_msgs/ControlStamped",), True, True),
    Topic("cmd_old", ("paced5g_msgs/ControlStamped",), True, False),
    Topic("delay", ("paced5g_msgs/DelayEstimate",), True, False),
    Topic("uav/predicted_state", ("paced5g_msgs/PredictedState",), True, False),
    Topic("obstacles/predicted_state", ("paced5g_msgs/PredictedObstacles",), True, False),  # every ball's track
    Topic("mpc/diagnostics", ("paced5g_msgs/MpcDiagnostics",), True, False),
    Topic("diagnostics", ("diagnostic_msgs/DiagnosticArray",), True, False),
    Topic("tunnel/stats", ("paced5g_msgs/TunnelStats",), True, True),
    Topic("sim/ground_truth", ("paced5g_msgs/SimGroundTruth",), False, True),
    Topic("cmd_vel", ("geometry_msgs/Twist",), False, True),
    Topic("arbiter/mode", ("std_msgs/String",), False, True),   # the onboard arbiter's state (latched)
)
# no longer published, still read from the bags of older runs
LEGACY = (
    Topic("obstacle/predicted_state", ("paced5g_msgs/PredictedState",), True, False),   # before issue 17
)
TYPES = collections.OrderedDict((t.name, t.types) for t in RECORDED + LEGACY)
EDGE_ONLY = tuple(t.name for t in RECORDED if t.edge and not t.onboard)
ONBOARD_ONLY = tuple(t.name for t in RECORDED if t.onboard and not t.edge)


def recorded(graph):
    """Absolute topic names the ``graph`` ("edge" or "onboard") records."""
    if graph not in ("edge", "onboard"):
        raise ValueError("graph must be edge or onboard, got %r" % (graph,))
    return ["/" + t.name for t in RECORDED if getattr(t, graph)]
