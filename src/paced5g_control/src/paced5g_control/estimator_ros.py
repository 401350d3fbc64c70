"""The state estimator pod's outgoing messages (ROS glue, no master needed): an
estimation_core.Prediction into a PredictedState, the delay estimate into a DelayEstimate.

Each publisher keeps one message and refills it: rospy serialises a message inside
``publish()`` before returning (a queued connection holds the bytes, not the object), so reusing
it is safe, and a fresh PredictedState with its Point / Vector3 sub-messages cost ~25-30 us to
build, at 100 Hz (bench/bench_producers.py).
"""
import rospy

from paced5g_msgs.msg import DelayEstimate, PredictedObstacle, PredictedObstacles, PredictedState


def prediction_msg():
    """A PredictedState to refill with :func:`fill_prediction` (frame ``world``)."""
    m = PredictedState()
    m.header.frame_id = "world"
    return m


def fill_prediction(m, pred, made_at, measurement_stamp):
    """Refill PredictedState ``m`` from ``pred`` (estimation_core.Prediction; UAV x of 8 with the
    attitude, obstacle x of 6: roll and pitch 0). ``made_at``: header.stamp (a rospy Time, edge
    clock); ``measurement_stamp``: the odometry's own header stamp, passed through unchanged (the
    key that joins a prediction to its odometry, in the bags and the timing marks). Returns ``m``."""
    x = pred.x.tolist()
    d = pred.disturbance.tolist() if hasattr(pred.disturbance, "tolist") else [float(v) for v in pred.disturbance]
    m.header.stamp = made_at
    m.measurement_stamp = measurement_stamp
    m.measurement_received = rospy.Time.from_sec(pred.measurement_received)
    m.tau = float(pred.tau)
    m.position.x, m.position.y, m.position.z = x[0], x[1], x[2]
    m.velocity.x, m.velocity.y, m.velocity.z = x[3], x[4], x[5]
    m.roll, m.pitch = (x[6], x[7]) if len(x) >= 8 else (0.0, 0.0)
    m.yaw = float(getattr(pred, "yaw", 0.0))
    m.active = bool(pred.active)
    m.predictor = pred.predictor
    m.last_cmd_seq = int(pred.last_cmd_seq)
    m.disturbance.x, m.disturbance.y, m.disturbance.z = d[0], d[1], d[2]
    m.disturbance_state = pred.disturbance_state
    m.clock_offset = float(pred.clock_offset)
    m.clock_offset_error = float(pred.clock_offset_error)
    m.clock_synced = bool(pred.clock_synced)
    return m


def obstacles_msg():
    """A PredictedObstacles to refill with :func:`fill_obstacles` (frame ``world``)."""
    m = PredictedObstacles()
    m.header.frame_id = "world"
    return m


def fill_obstacles(m, preds, made_at, stamp_of):
    """Refill PredictedObstacles ``m`` from ``preds`` (estimation_core.ObstaclePrediction list),
    keeping its PredictedObstacle entries for reuse. ``stamp_of(id, stamp)``: the rospy Time of
    that ball's odometry stamped ``stamp`` [s] (its header stamp, passed through). Returns ``m``."""
    items = m.obstacles
    while len(items) < len(preds):
        o = PredictedObstacle()
        o.state.header.frame_id = "world"
        items.append(o)
    del items[len(preds):]
    m.header.stamp = made_at
    for o, pred in zip(items, preds):
        o.id = int(pred.id)
        fill_prediction(o.state, pred.state, made_at, stamp_of(pred.id, pred.state.measurement_stamp))
        o.position_sigma, o.velocity_sigma = float(pred.position_sigma), float(pred.velocity_sigma)
        o.track, o.samples = pred.track, int(pred.samples)
    return m


def fill_delay(m, core, tau_new, seq, arrival):
    """Refill DelayEstimate ``m`` (None: a new one) from the core's delay estimator and clock
    offset after the loop-back ``seq`` that arrived at ``arrival`` [s edge]. Returns it."""
    m = DelayEstimate() if m is None else m
    d = core.delay
    m.header.stamp = rospy.Time.from_sec(arrival)
    m.tau_new, m.tau_hat, m.samples, m.rejected = float(tau_new), float(d.tau_hat), d.samples, d.rejected
    m.cmd_seq, m.method, m.changes = int(seq), d.method, d.changes
    m.clock_offset, m.clock_offset_error, m.clock_synced = core.clock_offset, core.clock_offset_error, core.clock_synced
    return m
