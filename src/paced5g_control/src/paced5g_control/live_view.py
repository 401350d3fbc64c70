"""What the live view draws (ROS-free): the newest plan, reference, obstacles and drone, at a low rate.

The edge's topics come at 30-100 Hz; rviz needs a few frames a second, and a viewer on a laptop
across the 5G link should not pull the control path's rates. The node keeps only the newest
input of each kind and, on its timer, asks :meth:`LiveView.frame` what to publish. Everything
here is plain tuples in the world frame (ENU, m); paced5g_control's live_view node turns them
into nav_msgs/Path, visualization_msgs/MarkerArray and a tf2 transform.

Only finite values are drawn: a NaN in a plan or a pose would make rviz drop the whole display,
so such an input is counted (``rejected``) and the previous one stays.
"""
import math
from collections import namedtuple
from dataclasses import dataclass

from paced5g_msgs.params import Params

# one obstacle to draw: its predicted centre, the sphere the MPC keeps clear (r_s + r_d + margin),
# whether the mpc avoids it (active) and its track state
Obstacle = namedtuple("Obstacle", "id position radius active track")
# the drone: position (3) and attitude quaternion (x, y, z, w)
Pose = namedtuple("Pose", "position orientation")
Frame = namedtuple("Frame", "plan reference obstacles drone")


@dataclass
class LiveViewParams(Params):
    SECTION = "live_view"

    publish_rate: float = 10.0  # [Hz] markers, paths and the transform
    max_age: float = 1.0        # [s] an input older than this is not drawn (the node stopped)
    frame_id: str = "world"
    child_frame_id: str = "uav"

    def check(self):
        if not (0.0 < self.publish_rate <= 50.0 and self.max_age > 0.0 and self.frame_id and self.child_frame_id):
            raise ValueError("live_view: need 0 < publish_rate <= 50 Hz, max_age > 0, frame names: %r" % (self,))


def _finite(values):
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


def _points(flat):
    """Rows of 3 of a flat sequence; None if its length is not a multiple of 3 or a value is not finite."""
    flat = list(flat)
    if len(flat) % 3 or not _finite(flat):
        return None
    return [tuple(flat[i:i + 3]) for i in range(0, len(flat), 3)]


class LiveView:
    """The newest input of each kind, with the time it came (any monotonic clock, seconds)."""

    def __init__(self, params, r_s, r_d):
        """``r_s``, ``r_d``: the NMPC's safety and obstacle radii [m] (nmpc.yaml): the drawn sphere."""
        if not (r_s >= 0.0 and r_d >= 0.0):
            raise ValueError("live_view: r_s and r_d must be >= 0")
        self.params = params
        self.clearance = r_s + r_d
        self._plan = self._reference = self._obstacles = self._drone = None
        self.rejected = 0

    def _keep(self, value, now):
        if value is None:
            self.rejected += 1
            return None
        return (now, value)

    def on_plan(self, flat_positions, now):
        """The mpc's predicted path (MpcDiagnostics.predicted_positions, rows of x, y, z)."""
        kept = self._keep(_points(flat_positions), now)
        self._plan = kept or self._plan

    def on_reference(self, positions, now):
        """The reference horizon's positions, a sequence of (x, y, z)."""
        pts = [tuple(p) for p in positions]
        kept = self._keep(pts if all(len(p) == 3 and _finite(p) for p in pts) else None, now)
        self._reference = kept or self._reference

    def on_obstacles(self, obstacles, now):
        """``obstacles``: (id, (x, y, z), margin, active, track) per track; margin [m] adds to r_s + r_d."""
        out = []
        for oid, pos, margin, active, track in obstacles:
            if not (_finite(pos) and len(pos) == 3 and math.isfinite(margin) and margin >= 0.0):
                self.rejected += 1
                continue
            out.append(Obstacle(int(oid), tuple(pos), self.clearance + margin, bool(active), str(track)))
        self._obstacles = (now, out)

    def on_drone(self, position, orientation, now):
        """The UAV's odometry pose: position (3), quaternion (x, y, z, w)."""
        q = tuple(orientation)
        ok = _finite(position) and _finite(q) and abs(sum(c * c for c in q) - 1.0) < 1e-3
        kept = self._keep(Pose(tuple(position), q) if ok else None, now)
        self._drone = kept or self._drone

    def _fresh(self, kept, now, empty):
        if kept is None or now - kept[0] > self.params.max_age:
            return empty
        return kept[1]

    def frame(self, now):
        """What to publish at ``now``: inputs older than max_age are drawn empty, not frozen."""
        return Frame(self._fresh(self._plan, now, []), self._fresh(self._reference, now, []),
                     self._fresh(self._obstacles, now, []), self._fresh(self._drone, now, None))
