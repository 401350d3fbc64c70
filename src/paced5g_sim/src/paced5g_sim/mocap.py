"""Motion capture as a ROS bridge sees it (ROS-free): noisy poses at a fixed rate, no velocity.

Vicon/OptiTrack bridges (vicon_bridge, mocap_optitrack, vrpn_client_ros) publish poses only;
the velocity the paper's estimator needs must be estimated from positions. This does it the
way such a bridge must: a finite difference of consecutive measured positions, smoothed by a
first-order low-pass. That adds noise and a lag (half a sample plus 1/(2 pi f_c)) that the
MPC's model does not know about, like the real thing (``output: odometry``, the default).

With ``output: transform`` (or ``pose``) the simulator publishes what a bridge publishes instead:
vicon_bridge-style TransformStamped (PoseStamped) poses, no velocity, with stamp jitter and
scripted occlusions during which nothing is published (vicon_bridge skips an occluded segment:
docs/sources.md#mocap-bridges),
and ``nodes/mocap_to_odometry`` (:mod:`paced5g_sim.mocap_odometry`) makes the odometry.
"""
import math
import random
from dataclasses import dataclass, field

from paced5g_msgs.params import Params

OUTPUTS = ("odometry", "transform", "pose")


@dataclass
class MocapParams(Params):
    SECTION = "mocap"   # of config/crazyflie.yaml

    rate: float = 100.0              # sample rate [Hz]
    position_noise: float = 0.0003   # std of each position coordinate [m] (Vicon: sub-mm)
    orientation_noise: float = 0.0   # std of a small rotation about each body axis [rad]
    velocity_cutoff: float = 20.0    # low-pass cut-off of the velocity estimate [Hz]
    seed: int = 1
    output: str = "odometry"         # odometry (velocity estimated here) | transform | pose (a bridge's poses)
    stamp_jitter: float = 0.0005     # transform/pose: std of a stamp's error [s], clipped at 3 std
    occlusions: list = field(default_factory=list)   # transform/pose: [t_start, duration] [s, scenario time]

    def check(self):
        if not (self.rate > 0 and self.position_noise >= 0 and self.orientation_noise >= 0
                and self.velocity_cutoff > 0):
            raise ValueError("mocap: need rate > 0, noise >= 0, velocity_cutoff > 0: %r" % (self,))
        if self.output not in OUTPUTS:
            raise ValueError("mocap.output must be one of %s, got %r" % (", ".join(OUTPUTS), self.output))
        if not 0.0 <= 3.0 * self.stamp_jitter < 0.5 / self.rate:
            raise ValueError("mocap.stamp_jitter %r: need 0 <= 3 std < half a sample period (stamps stay in order)"
                             % self.stamp_jitter)
        try:
            windows = [(float(a), float(d)) for a, d in self.occlusions]
        except (TypeError, ValueError):
            raise ValueError("mocap.occlusions must be a list of [t_start, duration], got %r"
                             % (self.occlusions,)) from None
        if not all(math.isfinite(a) and math.isfinite(d) and d > 0 for a, d in windows):
            raise ValueError("mocap.occlusions: finite starts, durations > 0: %r" % (self.occlusions,))
        self.occlusions = [list(w) for w in windows]


class MarkerTrack:
    """One tracked body: measured position/orientation and the bridge's velocity estimate."""

    def __init__(self, params, rng):
        self.p = params
        self.rng = rng
        self.dt = 1.0 / params.rate
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * params.velocity_cutoff * self.dt)
        self.reset()

    def reset(self):
        """Forget the history (the body was lost): the next sample starts the estimate afresh."""
        self._last = None
        self._vel = None

    def sample(self, position, quaternion=(1.0, 0.0, 0.0, 0.0)):
        """Measure a true pose; returns (position, quaternion, velocity estimate), tuples."""
        g, sd = self.rng.gauss, self.p.position_noise
        pos = tuple(c + g(0.0, sd) for c in position) if sd > 0 else tuple(position)
        q = quaternion
        so = self.p.orientation_noise
        if so > 0:
            q = _perturb(q, g(0.0, so), g(0.0, so), g(0.0, so))
        if self._last is None:
            vel = (0.0, 0.0, 0.0)       # one sample gives no velocity
        else:
            raw = tuple((a - b) / self.dt for a, b in zip(pos, self._last))
            if self._vel is None:
                vel = raw               # the first difference initialises the filter
            else:
                a = self.alpha
                vel = tuple(v + a * (r - v) for v, r in zip(self._vel, raw))
            self._vel = vel
        self._last = pos
        return pos, q, vel


def _perturb(q, ax, ay, az):
    """q (x) a small rotation with body-axis angles (ax, ay, az) [rad], renormalised."""
    w, x, y, z = q
    dw, dx, dy, dz = 1.0, 0.5 * ax, 0.5 * ay, 0.5 * az
    r = (w * dw - x * dx - y * dy - z * dz, w * dx + x * dw + y * dz - z * dy,
         w * dy - x * dz + y * dw + z * dx, w * dz + x * dy - y * dx + z * dw)
    n = math.sqrt(sum(c * c for c in r))
    return tuple(c / n for c in r)


class Mocap:
    """The motion-capture system: one track per named body, sampled on a fixed grid of times."""

    def __init__(self, params, names=("uav", "obstacle")):
        self.p = params
        rng = random.Random(params.seed)
        self.tracks = {n: MarkerTrack(params, random.Random(rng.getrandbits(64))) for n in names}
        self.period = 1.0 / params.rate
        self._k = 0
        self._jitter_rng = random.Random(rng.getrandbits(64))

    @property
    def bridge(self):
        """True when the simulator publishes a bridge's poses (output transform or pose)."""
        return self.p.output != "odometry"

    def occluded(self, scenario_t):
        """True inside a scripted occlusion window (scenario time [s]; None, before its origin: never)."""
        if scenario_t is None:
            return False
        return any(a <= scenario_t < a + d for a, d in self.p.occlusions)

    def stamp_error(self):
        """One stamp's error [s]: Gaussian, ``stamp_jitter`` std, clipped at 3 std."""
        sd = self.p.stamp_jitter
        if sd <= 0:
            return 0.0
        return max(-3.0 * sd, min(3.0 * sd, self._jitter_rng.gauss(0.0, sd)))

    def bridge_poses(self, samples, scenario_t):
        """What a bridge publishes of one frame of ``samples`` (:meth:`CrazyflieSim.sample_mocap`):
        [(name, position, quaternion (w, x, y, z), stamp error [s])] of the active bodies, none
        inside an occlusion window (a bridge publishes nothing for an occluded segment)."""
        if self.occluded(scenario_t):
            return []
        return [(name, pos, q, self.stamp_error()) for name, (active, pos, q, _) in samples.items() if active]

    def due(self, t):
        """True once per sample period, when time ``t`` [s] has reached the next sample instant."""
        if t + 1e-9 >= self._k * self.period:
            self._k = int(math.floor(t / self.period + 1e-6)) + 1
            return True
        return False
