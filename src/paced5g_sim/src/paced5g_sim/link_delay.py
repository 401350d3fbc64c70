"""Delay models of one direction of the emulated link (ROS-free): each ``draw()`` is one datagram's delay.

Configured by a mapping with a ``model`` key (see :mod:`paced5g_sim.link` for the profile
format); the other keys are the model's constructor arguments, so a missing or unknown one is a
ValueError naming the model. The random models take their own seeded ``random.Random``.
"""
import csv
import math
import os


class ConstantDelay:
    def __init__(self, value, **_):
        self.value = float(value)
        if not self.value >= 0:
            raise ValueError("constant delay must be >= 0, got %r" % (value,))

    def draw(self):
        return self.value


class _Gaussian:
    """A standard normal sequence, optionally AR(1)-correlated (a Gaussian copula for the delays)."""

    def __init__(self, rng, correlation):
        if not 0.0 <= correlation < 1.0:
            raise ValueError("delay correlation must be in [0, 1), got %r" % (correlation,))
        self.rng, self.rho = rng, correlation
        self.scale = math.sqrt(1.0 - correlation * correlation)
        self.z = rng.gauss(0.0, 1.0)

    def next(self):
        self.z = self.rho * self.z + self.scale * self.rng.gauss(0.0, 1.0)
        return self.z


def _mean_jitter_min(mean, jitter, min=0.0):  # noqa: A002 - the profile's key name
    mean, jitter, lo = float(mean), float(jitter), float(min)
    if not (jitter > 0 and mean > lo >= 0):
        raise ValueError("need jitter > 0 and mean > min >= 0 (got mean %r, jitter %r, min %r)" % (mean, jitter, lo))
    return mean, jitter, lo


class NormalDelay:
    """mean + jitter * N(0, 1), clamped at ``min`` (which shifts the mean up a little if min is near)."""

    def __init__(self, rng, mean, jitter, min=0.0, correlation=0.0):  # noqa: A002
        self.mean, self.jitter, self.min = _mean_jitter_min(mean, jitter, min)
        self.z = _Gaussian(rng, float(correlation))

    def draw(self):
        return max(self.min, self.mean + self.jitter * self.z.next())


class LogNormalDelay:
    """min + a lognormal with mean (mean - min) and standard deviation jitter: a right-skewed tail."""

    def __init__(self, rng, mean, jitter, min=0.0, correlation=0.0):  # noqa: A002
        self.mean, self.jitter, self.min = _mean_jitter_min(mean, jitter, min)
        m = self.mean - self.min
        self.sigma = math.sqrt(math.log(1.0 + (self.jitter / m) ** 2))
        self.mu = math.log(m) - 0.5 * self.sigma ** 2
        self.z = _Gaussian(rng, float(correlation))

    def draw(self):
        return self.min + math.exp(self.mu + self.sigma * self.z.next())


class ShiftedGammaDelay:
    """min + Gamma(k, theta) with k theta = mean - min and sqrt(k) theta = jitter (a common RTT model)."""

    def __init__(self, rng, mean, jitter, min=0.0):  # noqa: A002
        self.mean, self.jitter, self.min = _mean_jitter_min(mean, jitter, min)
        m = self.mean - self.min
        self.k = (m / self.jitter) ** 2
        self.theta = self.jitter ** 2 / m
        self.rng = rng

    def draw(self):
        return self.min + self.rng.gammavariate(self.k, self.theta)


class TraceDelay:
    """Replays a per-packet delay trace from a CSV file, one row per datagram (empty/NaN: lost)."""

    def __init__(self, file, column="delay", unit="s", loop=True, base_dir=""):  # noqa: A002
        path = file if os.path.isabs(file) else os.path.join(base_dir, file)
        scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6}.get(unit)
        if scale is None:
            raise ValueError("trace unit must be s, ms or us, got %r" % (unit,))
        self.values = []
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if column not in row:
                    raise ValueError("trace %s has no column %r (columns: %s)" % (path, column, list(row)))
                v = (row[column] or "").strip()
                d = float(v) * scale if v and v.lower() != "nan" else None
                if d is not None and not (math.isfinite(d) and d >= 0):
                    raise ValueError("trace %s: bad delay %r" % (path, v))
                self.values.append(d)
        if not self.values:
            raise ValueError("trace %s is empty" % path)
        self.loop = bool(loop)
        self.i = 0

    def draw(self):
        """Next delay [s], or None if the trace says this datagram is lost."""
        if self.i >= len(self.values):
            if not self.loop:
                return None
            self.i = 0
        d = self.values[self.i]
        self.i += 1
        return d


def make_delay(cfg, rng, base_dir=""):
    cfg = dict(cfg or {"model": "constant", "value": 0.0})
    model = cfg.pop("model", "constant")
    try:
        if model == "constant":
            return ConstantDelay(**cfg)
        if model == "normal":
            return NormalDelay(rng, **cfg)
        if model == "lognormal":
            return LogNormalDelay(rng, **cfg)
        if model == "shifted_gamma":
            return ShiftedGammaDelay(rng, **cfg)
        if model == "trace":
            return TraceDelay(base_dir=base_dir, **cfg)
    except TypeError as e:
        raise ValueError("delay model %s: %s" % (model, e)) from None
    raise ValueError("unknown delay model %r (constant, normal, lognormal, shifted_gamma, trace)" % (model,))
