"""Cumulative counters as diagnostic_msgs/DiagnosticArray, the one shape every edge node uses.

The state_estimator, mpc, optimizer and udp_tunnel nodes publish their counters at 1 Hz on ``diagnostics``
(the standard topic: rqt_runtime_monitor and diagnostic_aggregator read it, and it is recorded)
instead of inside per-step messages. Needs the generated messages, no master.
"""
import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

TOPIC = "diagnostics"


def counters_status(name, values, ok=True, message="", hardware_id="edge"):
    """DiagnosticStatus ``name`` of a flat mapping (keys sorted, values as text); OK or WARN."""
    return DiagnosticStatus(level=DiagnosticStatus.OK if ok else DiagnosticStatus.WARN, name=name, message=message,
                            hardware_id=hardware_id, values=[KeyValue(str(k), str(v)) for k, v in sorted(values.items())])


def publisher():
    """The publisher of ``diagnostics`` (latest only: a late array is superseded by the next)."""
    return rospy.Publisher(TOPIC, DiagnosticArray, queue_size=1)


def diagnostic_array(*statuses):
    """A DiagnosticArray of ``statuses`` stamped now."""
    arr = DiagnosticArray(status=list(statuses))
    arr.header.stamp = rospy.Time.now()
    return arr


def publish(pub, name, values, ok=True, message=""):
    """Publish one status ``name`` of the flat mapping ``values`` on ``pub`` (see :func:`publisher`)."""
    pub.publish(diagnostic_array(counters_status(name, values, ok, message)))


def status_values(status):
    """The values of a DiagnosticStatus as a dict, numbers parsed (the reading side, for tests)."""
    out = {}
    for kv in status.values:
        try:
            out[kv.key] = int(kv.value)
        except ValueError:
            try:
                out[kv.key] = float(kv.value)
            except ValueError:
                out[kv.key] = kv.value
    return out

