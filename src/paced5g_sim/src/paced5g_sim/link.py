"""Models of one direction of an emulated 5G link, and its counters (ROS-free, no sockets).

A :class:`Channel` decides, for each datagram entering at time t (seconds since the channel
started), whether it is lost and when each copy leaves: ``admit(t)`` returns the departure
times (none, one, or two with a duplicate). The UDP relay (:mod:`paced5g_sim.link_relay`)
sends at those times and reports back with ``delivered(...)``; :meth:`Channel.simulate` does
the same offline for tests.

Per-direction configuration (a mapping; see config/link_profiles/*.yaml):

    delay:     {model: constant, value: 0.030}
               {model: normal | lognormal | shifted_gamma, mean: 0.031, jitter: 0.005, min: 0.02,
                correlation: 0.0}          # correlation: AR(1) of successive delays (normal, lognormal)
               {model: trace, file: delays.csv, column: delay, unit: s | ms, loop: true}
    loss:      {model: none} | {model: bernoulli, p: 0.01}
               {model: gilbert_elliott, p_gb: 0.01, p_bg: 0.3, loss_good: 0.0, loss_bad: 1.0}
               {model: gilbert_elliott, rate: 0.02, mean_burst: 3}   # same, from rate and burst
    duplicate: 0.0        # probability that a datagram is sent twice (the copy draws its own delay)
    reorder:   false      # false: first in, first out (a later datagram never overtakes, as with
                          # 5G's in-order delivery); true: each copy leaves at its own drawn time,
                          # so reordering happens exactly when the drawn delays imply it
    outages:   [{start: 20.0, duration: 2.0, period: 0}]  # nothing enters or leaves meanwhile

Everything random is seeded per direction and per purpose (delay, loss, duplication), so a
run is reproducible and changing the loss model does not change the delays drawn.
"""
import csv
import math
import os
import random

DEFAULT_HISTOGRAM = {"max": 0.3, "bins": 150}   # applied-delay histogram: 2 ms bins up to 300 ms
ERROR_BIN = 1e-5                                 # delivery-error histogram: 10 us bins ...
ERROR_BINS = 2000                                # ... up to 20 ms (beyond: the overflow bin)


def _rng(seed, *purpose):
    return random.Random("paced5g-link/%s/%s" % (seed, "/".join(purpose)))


# --- delay models ----------------------------------------------------------------------------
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


# --- loss models -----------------------------------------------------------------------------
class NoLoss:
    def lost(self):
        return False


class BernoulliLoss:
    def __init__(self, rng, p):
        self.rng, self.p = rng, float(p)
        if not 0.0 <= self.p <= 1.0:
            raise ValueError("bernoulli loss p must be in [0, 1], got %r" % (p,))

    def lost(self):
        return self.rng.random() < self.p


class GilbertElliottLoss:
    """Two-state Markov loss: good -> bad with p_gb, bad -> good with p_bg (per datagram).

    With loss_good = 0 and loss_bad = 1 the loss rate is p_gb / (p_gb + p_bg) and loss bursts
    are geometric with mean length 1 / p_bg.
    """

    def __init__(self, rng, p_gb=None, p_bg=None, loss_good=0.0, loss_bad=1.0, rate=None, mean_burst=None):
        if rate is not None or mean_burst is not None:
            if p_gb is not None or p_bg is not None or rate is None or mean_burst is None:
                raise ValueError("gilbert_elliott: give either p_gb and p_bg, or rate and mean_burst")
            rate, mean_burst = float(rate), float(mean_burst)
            if not (0.0 < rate < 1.0 and mean_burst >= 1.0):
                raise ValueError("gilbert_elliott: need 0 < rate < 1 and mean_burst >= 1")
            p_bg = 1.0 / mean_burst
            p_gb = p_bg * rate / (1.0 - rate)
            loss_good, loss_bad = 0.0, 1.0
        if p_gb is None or p_bg is None:
            raise ValueError("gilbert_elliott: give either p_gb and p_bg, or rate and mean_burst")
        self.p_gb, self.p_bg = float(p_gb), float(p_bg)
        self.loss_good, self.loss_bad = float(loss_good), float(loss_bad)
        if not all(0.0 <= v <= 1.0 for v in (self.p_gb, self.p_bg, self.loss_good, self.loss_bad)):
            raise ValueError("gilbert_elliott: probabilities must be in [0, 1]")
        self.rng = rng
        self.bad = False

    @property
    def rate(self):
        pb = self.p_gb / (self.p_gb + self.p_bg) if self.p_gb + self.p_bg > 0 else 0.0
        return pb * self.loss_bad + (1.0 - pb) * self.loss_good

    def lost(self):
        r = self.rng.random()
        self.bad = (r >= self.p_bg) if self.bad else (r < self.p_gb)
        return self.rng.random() < (self.loss_bad if self.bad else self.loss_good)


def make_loss(cfg, rng):
    cfg = dict(cfg or {"model": "none"})
    model = cfg.pop("model", "none")
    try:
        if model == "none":
            return NoLoss()
        if model == "bernoulli":
            return BernoulliLoss(rng, **cfg)
        if model == "gilbert_elliott":
            return GilbertElliottLoss(rng, **cfg)
    except TypeError as e:
        raise ValueError("loss model %s: %s" % (model, e)) from None
    raise ValueError("unknown loss model %r (none, bernoulli, gilbert_elliott)" % (model,))


class Outages:
    """Scheduled outages: [{start, duration, period}] (period > 0 repeats it), seconds from the start."""

    def __init__(self, spec):
        self.windows = []
        for w in spec or []:
            w = dict(w)
            if "start" not in w or "duration" not in w:
                raise ValueError("outage needs start and duration [s], got %r" % (w,))
            start, dur, period = float(w.pop("start")), float(w.pop("duration")), float(w.pop("period", 0.0))
            if w or not (start >= 0 and dur > 0 and (period == 0 or period > dur)):
                raise ValueError("outage needs start >= 0, duration > 0, period 0 or > duration (extra keys: %s)"
                                 % sorted(w))
            self.windows.append((start, dur, period))

    def active(self, t):
        for start, dur, period in self.windows:
            if t < start:
                continue
            if (t - start) % period < dur if period > 0 else t < start + dur:
                return True
        return False


# --- statistics ------------------------------------------------------------------------------
class Histogram:
    def __init__(self, lo, hi, bins):
        self.lo, self.hi, self.bins = float(lo), float(hi), int(bins)
        self.width = (self.hi - self.lo) / self.bins
        self.counts = [0] * self.bins
        self.under = self.over = 0

    def add(self, x):
        i = int((x - self.lo) / self.width)
        if i < 0:
            self.under += 1
        elif i >= self.bins:
            self.over += 1
        else:
            self.counts[i] += 1

    def edges(self):
        return [self.lo + i * self.width for i in range(self.bins + 1)]

    def quantile(self, q):
        """Upper edge of the bin holding quantile q (None when empty; inf if in the overflow)."""
        n = sum(self.counts) + self.under + self.over
        if n == 0:
            return None
        need, acc = q * n, self.under
        if acc >= need and self.under:
            return self.lo
        for i, c in enumerate(self.counts):
            acc += c
            if acc >= need:
                return self.lo + (i + 1) * self.width
        return math.inf


class Running:
    """Welford mean / std, min, max."""

    def __init__(self):
        self.n, self.mean, self._m2 = 0, 0.0, 0.0
        self.min, self.max = math.inf, -math.inf

    def add(self, x):
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self._m2 += d * (x - self.mean)
        self.min, self.max = min(self.min, x), max(self.max, x)

    @property
    def std(self):
        return math.sqrt(self._m2 / self.n) if self.n > 1 else 0.0


class ChannelStats:
    COUNTERS = ("received", "delivered", "dropped_loss", "dropped_outage", "dropped_no_peer", "dropped_send_error",
                "duplicated", "reordered", "delayed", "held_in_order")

    def __init__(self, histogram=None):
        h = dict(DEFAULT_HISTOGRAM, **(histogram or {}))
        self.c = dict.fromkeys(self.COUNTERS, 0)
        self.delay = Running()            # applied delay: departure - arrival, as measured [s]
        self.scheduled = Running()        # drawn delay (after FIFO holding) [s]
        self.error = Running()            # departure - scheduled departure [s]
        self.hist = Histogram(0.0, float(h["max"]), int(h["bins"]))
        self.err_hist = Histogram(0.0, ERROR_BIN * ERROR_BINS, ERROR_BINS)

    def as_dict(self):
        d = dict(self.c)
        ok = self.delay.n > 0
        d.update(delay_mean=self.delay.mean if ok else None, delay_std=self.delay.std if ok else None,
                 delay_min=self.delay.min if ok else None, delay_max=self.delay.max if ok else None,
                 scheduled_delay_mean=self.scheduled.mean if ok else None,
                 delivery_error_mean=self.error.mean if ok else None,
                 delivery_error_p50=self.err_hist.quantile(0.5) if ok else None,
                 delivery_error_p99=self.err_hist.quantile(0.99) if ok else None,
                 delivery_error_max=self.error.max if ok else None,
                 histogram_edges=self.hist.edges(), histogram_counts=list(self.hist.counts),
                 histogram_overflow=self.hist.over)
        return d


class Channel:
    """One direction: loss, outages, delay, duplication, ordering; plus its counters."""

    def __init__(self, cfg, seed=1, name="up", base_dir="", histogram=None):
        cfg = dict(cfg or {})
        self.name = name
        self.delay = make_delay(cfg.pop("delay", None), _rng(seed, name, "delay"), base_dir)
        self.loss = make_loss(cfg.pop("loss", None), _rng(seed, name, "loss"))
        self.p_dup = float(cfg.pop("duplicate", 0.0))
        self.reorder = bool(cfg.pop("reorder", False))
        self.outages = Outages(cfg.pop("outages", None))
        if cfg:
            raise ValueError("link direction %s: unknown key(s) %s" % (name, sorted(cfg)))
        if not 0.0 <= self.p_dup <= 1.0:
            raise ValueError("link direction %s: duplicate must be in [0, 1]" % name)
        self._dup_rng = _rng(seed, name, "duplicate")
        self.stats = ChannelStats(histogram)
        self._seq = 0
        self._last_departure = -math.inf
        self._max_seq_out = -1

    def admit(self, t):
        """A datagram enters at ``t`` [s]. Returns [(departure time, entry seq)] for each copy to send."""
        st = self.stats.c
        st["received"] += 1
        seq = self._seq
        self._seq += 1
        if self.outages.active(t):
            st["dropped_outage"] += 1
            return []
        if self.loss.lost():
            st["dropped_loss"] += 1
            return []
        copies = 2 if self.p_dup > 0 and self._dup_rng.random() < self.p_dup else 1
        out = []
        for _ in range(copies):
            d = self.delay.draw()
            if d is None:                      # the trace marks this datagram lost
                st["dropped_loss"] += 1
                return []
            dep = t + d
            if not self.reorder and dep < self._last_departure:
                dep = self._last_departure     # FIFO: wait behind the one before
                st["held_in_order"] += 1
            if self.outages.active(dep):
                st["dropped_outage"] += 1
                continue
            self._last_departure = max(self._last_departure, dep)
            out.append((dep, seq))
        if len(out) == 2:
            st["duplicated"] += 1
        return out

    def delivered(self, seq, t_in, t_due, t_out):
        """A copy entered at ``t_in``, due at ``t_due``, actually left at ``t_out``."""
        s = self.stats
        s.c["delivered"] += 1
        if t_due > t_in:
            s.c["delayed"] += 1
        if seq < self._max_seq_out:
            s.c["reordered"] += 1
        self._max_seq_out = max(self._max_seq_out, seq)
        s.delay.add(t_out - t_in)
        s.scheduled.add(t_due - t_in)
        err = t_out - t_due
        s.error.add(err)
        s.err_hist.add(err)
        s.hist.add(t_out - t_in)

    def simulate(self, arrivals):
        """Offline: admit each arrival time, deliver every copy exactly on time, in departure order.

        Returns [(departure, entry seq, arrival)] in the order they leave.
        """
        pending = []
        for t in arrivals:
            pending.extend((dep, seq, t) for dep, seq in self.admit(t))
        pending.sort()
        for dep, seq, t in pending:
            self.delivered(seq, t, dep, dep)
        return pending


# --- profiles --------------------------------------------------------------------------------
def load_profile(name_or_path):
    """A link profile (config/link_profiles/<name>.yaml or a path) as a dict with up/down sections."""
    import yaml

    from paced5g_sim import paths

    path = paths.resolve(name_or_path, "link_profiles")
    with open(path) as f:
        prof = yaml.safe_load(f) or {}
    unknown = set(prof) - {"name", "description", "up", "down", "histogram"}
    if unknown or not ("up" in prof and "down" in prof):
        raise ValueError("link profile %s: needs 'up' and 'down' (unknown keys: %s)" % (path, sorted(unknown)))
    prof.setdefault("name", os.path.splitext(os.path.basename(path))[0])
    prof["base_dir"] = os.path.dirname(os.path.abspath(path))
    return prof


def channels(profile, seed=1):
    """The (up, down) Channels of a loaded profile, independently seeded."""
    h, base = profile.get("histogram"), profile.get("base_dir", "")
    return (Channel(profile["up"], seed, "up", base, h), Channel(profile["down"], seed, "down", base, h))
