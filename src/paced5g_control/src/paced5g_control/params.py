"""Every typed parameter set of the control package (ROS-free).

One set per section of config/*.yaml, all on :class:`paced5g_msgs.params.Params`: an unknown
key is an error, values are cast like the field defaults, ``check()`` validates ranges. Which
file holds which section, which node reads which, and the shipped files loaded typed are
:mod:`paced5g_control.config_files`.

One home for each fact: Ts and N live only in ``nmpc`` (config/nmpc.yaml). The MPC runs at
``NmpcConfig.rate`` = 1/Ts; the trajectory generator publishes at that rate, N + 1 +
``extra_points`` points ``Ts`` apart. The dataclass defaults equal the shipped values
(test_params), so ``NmpcConfig()`` in a benchmark is the configuration the pods fly.

The names that a choice may take (predictors, shapes, delay methods, ...) are listed here, the
bottom of the package, and the modules implementing them are checked against these lists by
the unit tests, so this module imports nothing of the package but the model's dimensions.

"""
import math
from dataclasses import dataclass, field

import numpy as np

from paced5g_control.model import NU, NX, hover_input
from paced5g_msgs.crazyflie_cmd import PWM_MAX, pwm_to_thrust
from paced5g_msgs.params import Params

# Names a choice may take; the implementing modules are tested against these.
INTEGRATORS = ("rk4", "euler")
TRANSCRIPTIONS = ("multiple_shooting", "single_shooting")
INPUT_REFERENCES = ("hover", "feedforward")
SOLVERS = ("rti_hpipm", "ipopt", "panoc")                      # paced5g_control.solvers.SOLVERS
PREDICTORS = ("none", "paper", "rollout")                     # paced5g_control.predictor.PREDICTORS
PAPER_POSITION_VELOCITY = ("old", "new", "mean")              # predictor.PaperPredictor
OBSTACLE_MODELS = ("kalman", "ballistic", "euler")            # obstacle_tracker (kalman), predictor.OBSTACLE_MODELS
DELAY_METHODS = ("cumulative", "ewma", "window")              # delay_estimator
SHAPES = ("circle", "fast_circle", "hover", "figure_eight", "waypoints")  # trajectory.make_shape
MAX_OBSTACLES = 16   # upper bound of nmpc.max_obstacles: each slot is a constraint row per stage


def _one_of(section, key, value, allowed):
    if value not in allowed:
        raise ValueError("%s.%s must be one of %s, got %r" % (section, key, ", ".join(allowed), value))


def _positive(section, obj, names, strict=True):
    for k in names:
        v = getattr(obj, k)
        if not (v > 0 if strict else v >= 0):
            raise ValueError("%s.%s must be %s, got %r" % (section, k, "> 0" if strict else ">= 0", v))


def typed(cls, value):
    """``value`` if it already is a ``cls``, else ``cls.from_dict(value)`` (a mapping or None):
    the one conversion for the library calls that also take a plain mapping."""
    return value if isinstance(value, cls) else cls.from_dict(value)


# --------------------------------------------------------------------------------------------
# config/model.yaml

@dataclass
class ModelParams(Params):
    """The UAV model of paper eqs. 1-4 (paced5g_control.model), nominal Crazyflie 2.0."""

    SECTION = "uav_model"

    mass: float = 0.027                     # m [kg]
    gravity: float = 9.81                   # |G| [m/s^2]
    drag: tuple = (0.23, 0.23, 0.1)         # diagonal of A [1/s]
    alpha_phi: float = 0.2                  # roll time constant [s]
    alpha_theta: float = 0.2                # pitch time constant [s]
    k_phi: float = 1.0                      # roll gain K_phi
    k_theta: float = 1.0                    # pitch gain K_theta

    def check(self):
        _positive(self.SECTION, self, ("mass", "alpha_phi", "alpha_theta"))
        _positive(self.SECTION, self, ("gravity",), strict=False)

    @property
    def hover_thrust(self):
        """F that balances gravity at level attitude [N]."""
        return self.mass * self.gravity

    def hover_input(self, disturbance=None):
        """[F, phi_d, theta_d] holding still against gravity and the acceleration bias (model.hover_input)."""
        return hover_input(self, disturbance)


# --------------------------------------------------------------------------------------------
# config/nmpc.yaml

@dataclass
class NmpcConfig(Params):
    """Horizon, weights and bounds of the NMPC (paper eqs. 14-19; SI units, angles in rad).

    The thrust bounds are the Crazyflie's 16-bit motor command (``thrust_min_pwm``,
    ``thrust_max_pwm``), what a user of the drone knows them as; ``thrust_min``/``thrust_max``
    are the same bounds in newtons through paced5g_msgs.crazyflie_cmd, the one thrust map.
    """

    SECTION = "nmpc"

    horizon: int = 60                      # N
    Ts: float = 1.0 / 30.0                 # sample time [s]; the MPC's period (rate = 1/Ts)
    integrator: str = "rk4"                # "rk4" or "euler" (the paper's)
    integrator_steps: int = 1              # integrator steps per Ts
    transcription: str = "multiple_shooting"  # set by the solver back-end, not shipped
    Q_x: tuple = (40.0, 40.0, 60.0, 4.0, 4.0, 4.0, 0.0, 0.0)   # on [p, v, phi, theta] error
    Q_du: tuple = (1000.0, 80.0, 80.0)     # on [F N, phi_d rad, theta_d rad] per step
    Q_u: tuple = (10.0, 1.0, 1.0)          # on u - u^r
    input_reference: str = "hover"         # "hover" (the paper) or "feedforward"
    thrust_min_pwm: int = 10000            # F bounds as the motor command (0.052 N .. 0.557 N)
    thrust_max_pwm: int = 60000
    angle_max: float = 0.4363              # |phi_d|, |theta_d| [rad] (25 deg)
    dphi_max: float = 0.1                  # |phi_d,j - phi_d,j-1| [rad per step] (eq. 17)
    dtheta_max: float = 0.1                # (eq. 18)
    r_s: float = 0.2                       # safety radius [m]
    r_d: float = 0.1                       # obstacle (collision sphere) radius [m]
    slack_l1: float = 2.0e3                # exact penalty on the sphere violation [1/m^2]
    slack_l2: float = 1.0e3                # its quadratic part [1/m^4]
    obstacle_gravity: float = 9.81         # the obstacle falls freely [m/s^2]
    max_obstacles: int = 3                 # K: obstacle slots in the solver (sizes its structures)

    def check(self):
        s = self.SECTION
        if self.horizon < 1 or self.integrator_steps < 1 or not self.Ts > 0:
            raise ValueError("%s: horizon, integrator_steps and Ts must be positive" % s)
        if not 1 <= self.max_obstacles <= MAX_OBSTACLES:
            raise ValueError("%s.max_obstacles must be in 1..%d, got %r" % (s, MAX_OBSTACLES, self.max_obstacles))
        _one_of(s, "integrator", self.integrator, INTEGRATORS)
        _one_of(s, "transcription", self.transcription, TRANSCRIPTIONS)
        _one_of(s, "input_reference", self.input_reference, INPUT_REFERENCES)
        for name, n in (("Q_x", NX), ("Q_du", NU), ("Q_u", NU)):
            q = getattr(self, name)
            if len(q) != n or any(not (math.isfinite(v) and v >= 0) for v in q):
                raise ValueError("%s.%s must be %d finite numbers >= 0, got %r" % (s, name, n, q))
        for key in ("thrust_min_pwm", "thrust_max_pwm"):
            if not 0 <= getattr(self, key) <= PWM_MAX:
                raise ValueError("%s.%s must be a motor command in 0..%d, got %r" % (s, key, PWM_MAX, getattr(self, key)))
        _positive(s, self, ("angle_max", "dphi_max", "dtheta_max", "r_s", "r_d", "slack_l1",
                            "slack_l2", "obstacle_gravity"), strict=False)
        if not self.thrust_min_pwm < self.thrust_max_pwm:
            raise ValueError("%s: thrust_min_pwm must be below thrust_max_pwm" % s)
        if self.slack_l1 <= 0 and self.slack_l2 <= 0:
            raise ValueError("%s: the obstacle slack needs a positive weight" % s)

    @property
    def rate(self):
        """The control rate [Hz]: one command per Ts."""
        return 1.0 / self.Ts

    @property
    def thrust_min(self):
        """Lower thrust bound [N]."""
        return pwm_to_thrust(self.thrust_min_pwm)

    @property
    def thrust_max(self):
        """Upper thrust bound [N]."""
        return pwm_to_thrust(self.thrust_max_pwm)

    @property
    def u_min(self):
        return np.array([self.thrust_min, -self.angle_max, -self.angle_max])

    @property
    def u_max(self):
        return np.array([self.thrust_max, self.angle_max, self.angle_max])

    @property
    def du_max(self):
        """Per-step bound on [F, phi_d, theta_d]: thrust is not rate-bounded in the paper."""
        return np.array([np.inf, self.dphi_max, self.dtheta_max])


# --------------------------------------------------------------------------------------------
# config/optimizer.yaml

@dataclass
class RtiHpipmOptions(Params):
    """optimizer.solvers.rti_hpipm (solvers.RtiHpipm). The defaults are the library's (no code
    generation, so unit tests need no compiler); the shipped file turns code generation on."""

    SECTION = "optimizer.solvers.rti_hpipm"

    codegen: bool = False                  # generate C once, compile, cache (false: CasADi's SX VM)
    iterations: int = 1                    # Gauss-Newton iterations per call (1 = real-time iteration)
    extra_iterations: int = 2              # more while the new plan still enters the sphere by more than
    extra_iterations_threshold: float = 0.02  # ... this [m] (a ball just thrown)
    regularisation: float = 1e-8           # added to the Gauss-Newton Hessian's diagonal
    hpipm: dict = field(default_factory=dict)  # HPIPM options over solvers.RtiHpipm's (CasADi names)

    def check(self):
        s = self.SECTION
        _positive(s, self, ("iterations",))
        _positive(s, self, ("extra_iterations", "extra_iterations_threshold", "regularisation"), strict=False)


@dataclass
class IpoptOptions(Params):
    """optimizer.solvers.ipopt (solvers.Ipopt)."""

    SECTION = "optimizer.solvers.ipopt"

    codegen: bool = False
    ipopt: dict = field(default_factory=dict)   # IPOPT options over solvers.Ipopt's


@dataclass
class PanocOptions(Params):
    """optimizer.solvers.panoc (solvers.Panoc, CasADi's alpaqa plugin): never code-generated."""

    SECTION = "optimizer.solvers.panoc"

    alpaqa: dict = field(default_factory=dict)  # {alm|panoc|lbfgs: {...}} over solvers.Panoc's


SOLVER_OPTIONS = {"rti_hpipm": RtiHpipmOptions, "ipopt": IpoptOptions, "panoc": PanocOptions}


@dataclass
class OptimizerConfig(Params):
    """The optimizer pod: which back-end, its options, where compiled solvers are cached."""

    SECTION = "optimizer"

    solver: str = "rti_hpipm"              # rti_hpipm | ipopt | panoc
    cache_dir: str = ""                    # "" = $PACED5G_SOLVER_CACHE or <workspace>/.paced5g/solver_cache
    compiler: str = "gcc"
    compiler_flags: list = field(default_factory=lambda: ["-O1"])
    solvers: dict = field(default_factory=dict)  # {back-end: mapping}, typed by SOLVER_OPTIONS

    def check(self):
        s = self.SECTION
        _one_of(s, "solver", self.solver, SOLVERS)
        if not self.compiler or not all(isinstance(f, str) for f in self.compiler_flags):
            raise ValueError("%s: compiler must be named and compiler_flags must be strings" % s)
        for name, options in self.solvers.items():
            _one_of(s, "solvers", name, SOLVERS)
            SOLVER_OPTIONS[name].from_dict(options)     # a typo in a back-end's options fails here

    def options(self, solver=None):
        """The typed options of ``solver`` (default: the chosen one)."""
        name = solver or self.solver
        return SOLVER_OPTIONS[name].from_dict(self.solvers.get(name))


# --------------------------------------------------------------------------------------------
# config/mpc.yaml

@dataclass
class MpcConfig(Params):
    """The MPC pod (paced5g_control.mpc_core, SI units); its period is ``nmpc.Ts``."""

    SECTION = "mpc"

    wait_for_state: float = 0.012    # a step waits this long for a fresh prediction (0: plain timer) [s]
    time_budget: float = 0.025       # optimizer call timeout [s] (then the fallback is sent)
    state_max_age: float = 0.25      # a prediction made longer ago than this is stale [s]
    reference_max_age: float = 1.0   # an older reference is stale: its end point is held [s]
    obstacle_max_age: float = 0.25   # an older obstacle prediction counts as no obstacle [s]
    obstacle_k_sigma: float = 2.0    # r_extra = k_sigma (sigma_p + sigma_v t_c), t_c the closest approach [-]
    obstacle_margin_max: float = 0.1  # r_extra is capped at this [m]
    uplink_delay: float = -1.0       # d_up for the alignment [s]; < 0: auto (see mpc_core)
    max_clock_offset: float = 0.5    # auto d_up is trusted up to this [s]
    max_extrapolation: float = 0.5   # beyond the reference's ends, extrapolate this long [s]
    blind_after: float = 0.5         # a fallback from a solved plan older than this is BLIND [s]
    yaw_setpoint: float = 0.0        # the yaw held (the model has none: paced5g_control.yaw_hold) [rad, ENU]
    yaw_gain: float = 1.5            # P gain of the yaw hold: yaw rate per yaw error [1/s] (0: no hold)
    yaw_rate_max: float = 3.490659   # yaw hold's rate clamp [rad/s] (200 deg/s, the driver's range)
    reference_future_tolerance: float = 0.5  # a reference stamped this far after its arrival is refused [s]
    state_future_tolerance: float = 0.1      # a prediction made (edge clock) this far after its arrival is refused [s]
    resync_after: float = 0.2        # an input stream refused (time) this long: its newest valid input is accepted [s]
    abandon_after: float = 0.5       # an optimizer call outstanding this long is abandoned, the connection re-made [s]
    service: str = "optimizer/solve"
    service_wait: float = 60.0       # wait this long for the optimizer at start-up [s] (first compile ~1 min)

    def check(self):
        s = self.SECTION
        _positive(s, self, ("time_budget", "state_max_age", "blind_after", "resync_after", "abandon_after"))
        _positive(s, self, ("wait_for_state", "reference_max_age", "obstacle_max_age", "max_clock_offset",
                            "obstacle_k_sigma", "obstacle_margin_max",
                            "max_extrapolation", "service_wait", "reference_future_tolerance",
                            "state_future_tolerance"), strict=False)
        if not self.service:
            raise ValueError("%s.service must name the optimizer's service" % s)
        if not (-math.pi <= self.yaw_setpoint <= math.pi and 0.0 <= self.yaw_gain < math.inf
                and 0.0 < self.yaw_rate_max <= math.radians(200.0) + 1e-6):
            raise ValueError("%s: need yaw_setpoint in [-pi, pi] rad, yaw_gain >= 0, 0 < yaw_rate_max <= 200 deg/s "
                             "(%r, %r, %r)" % (s, self.yaw_setpoint, self.yaw_gain, self.yaw_rate_max))
        if not self.abandon_after >= self.time_budget:
            raise ValueError("%s.abandon_after (%g s) must be >= time_budget (%g s)"
                             % (s, self.abandon_after, self.time_budget))

    def check_with(self, nmpc):
        """What depends on the period: a step's wait for a prediction must end within it."""
        if not self.wait_for_state < nmpc.Ts:
            raise ValueError("mpc.wait_for_state (%g s) must be below nmpc.Ts (%g s)" % (self.wait_for_state, nmpc.Ts))


# --------------------------------------------------------------------------------------------
# config/estimator.yaml

@dataclass
class DelayConfig(Params):
    """The delay estimator (paced5g_control.delay_estimator): ``state_estimator/delay``."""

    SECTION = "state_estimator.delay"

    method: str = "cumulative"       # cumulative (eq. 5) | ewma | window
    prior: float = 0.0               # tau_hat before the first sample [s]
    max_delay: float = 1.0           # samples above this are rejected [s]
    outlier_k: float = 6.0           # robust sigmas off the median that reject a sample (<= 0: off)
    outlier_history: int = 50        # samples in that median / MAD
    outlier_min_samples: int = 10    # no outlier gate before this many samples
    outlier_floor: float = 0.01      # smallest robust sigma [s]
    ewma_weight: float = 0.05        # method ewma: weight of the newest sample
    window: int = 60                 # method window: samples averaged
    change_detection: bool = True    # restart the estimate on a lasting delay change (False: eq. 5 exactly)
    change_samples: int = 6          # ... when this many samples in a row lie on one side of tau_hat
    change_k: float = 4.0            # ... by more than this many robust sigmas
    change_floor: float = 0.02       # ... and more than this [s]

    def check(self):
        s = self.SECTION
        _one_of(s, "method", self.method, DELAY_METHODS)
        _positive(s, self, ("max_delay",))
        if not 0.0 <= self.prior <= self.max_delay:
            raise ValueError("%s.prior must be in [0, max_delay], got %r" % (s, self.prior))
        if self.outlier_history < 3 or self.outlier_floor < 0.0 or self.outlier_min_samples < 0:
            raise ValueError("%s: outlier_history must be >= 3, outlier_floor and outlier_min_samples >= 0" % s)
        if not 0.0 < self.ewma_weight <= 1.0:
            raise ValueError("%s.ewma_weight must be in (0, 1], got %r" % (s, self.ewma_weight))
        if self.window < 1:
            raise ValueError("%s.window must be >= 1, got %r" % (s, self.window))
        if self.change_samples < 3:
            raise ValueError("%s.change_samples must be >= 3 (a median of fewer is not robust), got %r"
                             % (s, self.change_samples))
        _positive(s, self, ("change_k", "change_floor"))


@dataclass
class DisturbanceConfig(Params):
    """The disturbance observer (paced5g_control.disturbance_observer): ``state_estimator/disturbance``."""

    SECTION = "state_estimator.disturbance"

    enabled: bool = True             # False: d = 0 everywhere (the paper's model)
    bound: tuple = (2.0, 2.0, 3.0)   # |d_x|, |d_y|, |d_z| at most [m/s^2]
    disturbance_noise: float = 1.0   # random walk of d [m/s^2 per sqrt(s)]: how fast d may change
    acceleration_noise: float = 0.5  # unmodelled acceleration [m/s^2 per sqrt(s)] (attitude model error)
    position_noise: float = 0.001    # odometry position noise [m]
    velocity_noise: float = 0.0      # odometry velocity noise [m/s]; 0: velocity not used (lags)
    initial_std: float = 1.0         # std of d after a reset [m/s^2]
    initial_velocity_std: float = 0.1  # std of v when (re)started from a position only [m/s]
    max_gap: float = 0.1             # odometry farther apart re-initialises p, v (d kept) [s]
    gate: float = 8.0                # innovations beyond this many sigmas are dropped (0: off)
    gate_resync: int = 5             # ... this many in a row re-initialise p, v
    ground_height: float = 0.03      # below this the floor holds the drone: d held at 0 [m]
    input_timeout: float = 0.2       # no loop-back for this long: the input is not ours, d frozen [s]
    saturation_margin: float = 0.01  # a command this close to a bound [N or rad] is saturated: d frozen
    thrust_time_constant: float = 0.1  # the rotors' lag the observer assumes [s]: the slow side (docs/disturbance_observer.md)

    def check(self):
        s = self.SECTION
        if len(self.bound) != 3 or any(not (math.isfinite(b) and b >= 0) for b in self.bound):
            raise ValueError("%s.bound must be 3 finite numbers >= 0, got %r" % (s, self.bound))
        _positive(s, self, ("disturbance_noise", "acceleration_noise", "position_noise", "initial_std",
                            "initial_velocity_std", "max_gap", "input_timeout"))
        _positive(s, self, ("velocity_noise", "gate", "gate_resync", "saturation_margin", "thrust_time_constant"),
                  strict=False)


@dataclass
class OdometryLimits(Params):
    """What an odometry may say (paced5g_control.odometry.limit_problem and the time checks of
    estimation_core): ``state_estimator/limits``. Positions [m, world], speed [m/s], times [s]."""

    SECTION = "state_estimator.limits"

    volume_min: tuple = (-10.0, -10.0, -1.0)  # the flight volume's lower corner [m]
    volume_max: tuple = (10.0, 10.0, 10.0)    # ... and upper corner [m]
    max_speed: float = 20.0          # a faster odometry is refused [m/s]
    future_tolerance: float = 0.05   # stamp - clock_offset later than its arrival by more: refused [s]
    jump_tolerance: float = 0.1      # stamp ahead of the recent ones by more than their arrival gap + this: refused [s]
    jump_window: float = 10.0        # "the recent ones": accepted in this long [s]
    resync_after: float = 0.2        # everything refused for this long: the newest is the new baseline [s]
    late_tolerance: float = 0.3      # lag (arrival - stamp) above the recent smallest by more: refused as late [s]
    late_resync_after: float = 1.0   # everything late for this long: a lasting change, the newest is the baseline [s]

    def check(self):
        s = self.SECTION
        if not all(lo < hi for lo, hi in zip(self.volume_min, self.volume_max)):
            raise ValueError("%s: volume_min must be below volume_max on every axis, got %r, %r"
                             % (s, self.volume_min, self.volume_max))
        _positive(s, self, ("max_speed", "future_tolerance", "jump_tolerance", "jump_window", "resync_after",
                           "late_tolerance", "late_resync_after"))


@dataclass
class ObstacleConfig(Params):
    """The obstacle tracker (paced5g_control.obstacle_tracker): ``state_estimator/obstacles``.

    One ballistic Kalman filter per ball on its position samples; noise as the sim's mocap
    (paced5g_sim mocap.py: 0.3 mm) with a margin. SI units, world frame (Z up)."""

    SECTION = "state_estimator.obstacles"

    max_tracks: int = 6              # balls tracked at once; a sample of one more is dropped (counted)
    measurement_noise: float = 0.0005  # std of each measured position coordinate [m]
    stamp_noise: float = 0.0005      # std of a sample's stamp against its capture time [s] (x the speed: noise)
    acceleration_noise: float = 0.1  # white acceleration the model misses (drag, spin) [m/s^2/sqrt(s)]
    initial_velocity_sigma: float = 10.0  # std of v when a track starts from one position [m/s]
    activation_sigma: float = 0.02   # active only while the predicted position's sigma is below this [m]
    gate: float = 5.0                # samples this many sigmas off the prediction (sqrt NIS, 3 dof) are gated
    gate_resync: int = 3             # ... this many in a row: a bounce ends the track, else it restarts from them
    bounce_speed: float = 1.0        # a velocity component reversed by more than this is a bounce [m/s]
    floor: float = 0.0               # floor height [m]
    radius: float = 0.05             # ball radius: centre below floor + radius is floor contact [m]
    volume_min: tuple = (-10.0, -10.0, -1.0)  # tracking volume, lower corner [m]; outside: the track ends
    volume_max: tuple = (10.0, 10.0, 10.0)    # ... upper corner [m]
    drag: float = 0.0                # quadratic drag k in a = g - k |v| v [1/m] (0: off, the paper's free fall)
    drag_max_step: float = 0.01      # with drag: integration step of the EKF's prediction [s]

    def check(self):
        s = self.SECTION
        _positive(s, self, ("max_tracks", "measurement_noise", "initial_velocity_sigma", "activation_sigma",
                            "gate", "gate_resync", "bounce_speed", "drag_max_step"))
        _positive(s, self, ("acceleration_noise", "stamp_noise", "radius", "drag"), strict=False)
        if not all(lo < hi for lo, hi in zip(self.volume_min, self.volume_max)) or len(self.volume_min) != 3 \
                or len(self.volume_max) != 3:
            raise ValueError("%s: volume_min must be below volume_max on all 3 axes, got %r, %r"
                             % (s, self.volume_min, self.volume_max))


@dataclass
class EstimatorConfig(Params):
    """The state estimator pod (paced5g_control.estimation_core), ``state_estimator``."""

    SECTION = "state_estimator"

    compensation: bool = True        # False: the paper's "without estimator" (tau = 0)
    predictor: str = "rollout"       # rollout | paper | none
    paper_position_velocity: str = "old"  # eq. 11 velocity of the paper predictor: old | new | mean
    rollout_max_step: float = 0.02   # RK4 step of the rollout [s]
    obstacle_model: str = "kalman"   # kalman (obstacle_tracker) | ballistic (exact free fall) | euler (eq. 15), from the odometry
    obstacle_max_age: float = 0.5    # obstacle odometry older than this is treated as absent [s]
    obstacle_keepalive: float = 0.1  # an absent obstacle's unchanged prediction is published this often [s]
    max_tau: float = 0.5             # predictions never reach further than this [s]
    history_size: int = 256          # commands kept for the rollout
    clock_window: float = 10.0       # onboard clock offset: loop-backs of the last this long [s] (clock_offset.py)
    clock_rtt_margin: float = 0.01   # ... whose round trip is within this of their fastest [s]
    limits: OdometryLimits = field(default_factory=OdometryLimits)
    delay: DelayConfig = field(default_factory=DelayConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)
    # read by the node only (nodes/state_estimator), not by the core [s]; 0: off
    log_period: float = 10.0
    diagnostics_period: float = 1.0

    def check(self):
        s = self.SECTION
        _one_of(s, "predictor", self.predictor, PREDICTORS)
        _one_of(s, "paper_position_velocity", self.paper_position_velocity, PAPER_POSITION_VELOCITY)
        _one_of(s, "obstacle_model", self.obstacle_model, OBSTACLE_MODELS)
        _positive(s, self, ("rollout_max_step", "obstacle_max_age", "obstacle_keepalive", "history_size",
                            "clock_window"))
        _positive(s, self, ("max_tau", "log_period", "diagnostics_period", "clock_rtt_margin"), strict=False)
        self.limits.check()
        self.delay.check()
        self.disturbance.check()
        self.obstacles.check()


# --------------------------------------------------------------------------------------------
# config/trajectory.yaml

@dataclass
class TrajectoryConfig(Params):
    """The trajectory generator (paced5g_control.trajectory, .reference_clock); dt, N and rate come from nmpc."""

    SECTION = "trajectory_generator"

    extra_points: int = 15           # beyond N + 1, so the MPC aligns a delayed state without extrapolating
    shape: str = "fast_circle"       # circle (the paper's), fast_circle, hover, figure_eight, waypoints
    hold: float = 0.0                # hold the first point this long before the shape starts [s]
    start_on: str = "cmd_stamped"    # the shape's clock starts at the first message here ("" = at start)
    radius: float = 1.0              # [m] (figure_eight: half its width)
    speed: float = 0.5               # fast_circle tangential speed; figure_eight r w [m/s]
    center: tuple = (0.0, 0.0)       # [m]
    z: float = 0.8                   # [m]
    position: tuple = (0.0, 1.0, 0.8)  # hover point [m]
    waypoints: list = field(default_factory=lambda: [[0.0, 0.0, 1.0, 0.8], [4.0, 1.0, 0.0, 0.8],
                                                     [8.0, 0.0, -1.0, 0.8], [12.0, -1.0, 0.0, 0.8],
                                                     [16.0, 0.0, 1.0, 0.8]])  # rows [t s, x m, y m, z m]
    file: str = ""                   # waypoints from a CSV (rows t,x,y,z) instead
    loop: bool = False               # waypoints: repeat after the last one
    # pause and rejoin (paced5g_control.reference_clock)
    pause: bool = True               # pause the shape while no command is looped back (false: never)
    pause_after: float = 0.3         # no cmd_old for this long: the drone is not flying our commands [s]
    rejoin_speed: float = 0.3        # rejoin the frozen point along a line at most this fast [m/s]
    rejoin_accel: float = 0.5        # ... and accelerating at most this much [m/s^2]
    ramp_time: float = 2.0           # then the shape's time rate rises from 0 to 1 over this [s]
    start_radius: float = 0.1        # a drone this close to the first point (horizontally, not above) takes off as ever [m]
    odometry_max_age: float = 0.5    # older uav/odometry is no drone position [s]
    odometry_wait: float = 3.0       # publish nothing for up to this long before the first odometry [s]
    # which odometry is sane: the state estimator's limits (OdometryLimits, state_estimator.limits)

    def check(self):
        s = self.SECTION
        _one_of(s, "shape", self.shape, SHAPES)
        _positive(s, self, ("radius", "pause_after", "rejoin_speed", "rejoin_accel", "odometry_max_age"))
        _positive(s, self, ("extra_points", "hold", "speed", "ramp_time", "start_radius", "odometry_wait"),
                  strict=False)

    def points(self, nmpc):
        """Points per published horizon - 1 (``sample_horizon``'s n): N + extra_points."""
        return nmpc.horizon + self.extra_points
