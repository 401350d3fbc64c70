"""Closed-loop delay estimate tau_hat from the command loop-back (paper eq. 5), ROS-free.

A sample is ``tau_new = edge arrival time of cmd_old - its stamp`` [s], one clock (the edge's).
Three ways to fold samples into ``tau_hat``, chosen by ``method``:

- ``"cumulative"``: eq. 5 exactly, ``tau_hat(k+1) = tau_hat(k) + (tau_new - tau_hat(k)) / (k+1)``.
  That is the arithmetic mean of every accepted sample so far (the paper calls it a moving
  average; it is a cumulative one and reacts ever more slowly to a change of the link).
- ``"ewma"``: ``tau_hat += w (tau_new - tau_hat)``; the first sample initialises it.
- ``"window"``: mean of the last ``window`` accepted samples.

Before the first accepted sample ``tau_hat`` is ``prior`` (default 0: eq. 5's tau(0) = 0). For
all three methods the first accepted sample replaces the prior entirely (for eq. 5 this holds
whatever tau(0) is, because its first weight is 1/1).

Screening (before a sample is folded in); a rejected sample is counted by reason in
``rejected_by`` and leaves ``tau_hat`` unchanged:

- ``non_finite``: NaN or infinite; ``negative``: below 0 (a stamp from the future);
- ``above_max``: above ``max_delay`` [s] (default 1 s: e.g. the 5 s sample of a command that
  survived a link outage);
- ``outlier``: further than ``outlier_k`` robust standard deviations (1.4826 MAD, at least
  ``outlier_floor``) from the median of the last ``outlier_history`` plausible samples, once
  ``outlier_min_samples`` of them exist. That reference history holds every finite sample in
  [0, max_delay], the rejected outliers included, so one absurd sample is dropped but a lasting
  change of the link's delay moves the median and is accepted after about half the history.
  ``outlier_k <= 0`` turns this gate off.

Change detection (``change_detection``, on by default; off, ``cumulative`` is eq. 5 exactly):
eq. 5's mean reacts ever more slowly and the outlier gate refuses the first samples of a real
step (a step 60 -> 320 ms: the first 21 refused, the mean at 130 ms after 3 s, 115 ms 13 s after
the link came back to 85 ms). The detector sees every sample that passed the first three screens,
outliers included. When the last ``change_samples`` of them all lie on the same side of
``tau_hat`` by more than ``max(change_k * sigma, change_floor)`` (sigma: 1.4826 MAD of the
outlier history, over the samples since the last change), the estimate restarts from their
median (``cumulative`` goes on as if it had had those samples only; ``window``: they fill the
window), the outlier history restarts with them, and ``changes`` counts it. A step is followed ``change_samples`` samples after its
first one arrives (6 at 30 Hz: 0.17 s); one or two outliers never move it.
"""
import collections
import math

from paced5g_control.clock_offset import median
from paced5g_control.params import DelayConfig, typed

REJECT_REASONS = ("non_finite", "negative", "above_max", "outlier")

_MAD_TO_SIGMA = 1.4826  # MAD of a normal distribution times this is its standard deviation


class DelayEstimator:
    """Screening and counters shared by the three methods; subclasses define ``_fold``.

    Build one with :func:`make_delay_estimator`: the settings are checked there (DelayConfig).
    """

    method = None

    def __init__(self, prior=0.0, max_delay=1.0, outlier_k=6.0, outlier_history=50,
                 outlier_min_samples=10, outlier_floor=0.01, change_detection=False, change_samples=6,
                 change_k=4.0, change_floor=0.02):
        self.prior = float(prior)
        self.max_delay = float(max_delay)
        self.outlier_k = float(outlier_k)
        self.outlier_min_samples = int(outlier_min_samples)
        self.outlier_floor = float(outlier_floor)
        self._reference = collections.deque(maxlen=int(outlier_history))
        self.tau_hat = self.prior
        self.samples = 0            # accepted samples
        self.rejected = 0           # rejected samples, all reasons
        self.rejected_by = dict.fromkeys(REJECT_REASONS, 0)
        self.last_sample = None     # latest tau_new passed to update()
        self.last_reason = None     # why it was rejected (None: accepted)
        self.change_detection = bool(change_detection)
        self.change_k = float(change_k)
        self.change_floor = float(change_floor)
        self._recent = collections.deque(maxlen=int(change_samples))  # screened samples, for the detector
        self._n = 0                 # samples in the current estimate (since the start or the last change)
        self._since_change = 0      # samples added to the outlier history since the last change
        self.changes = 0            # restarts of the estimate on a delay change
        self.last_change = None     # (tau_hat before, tau_hat after) of the latest one

    def update(self, tau_new):
        """Screen one sample ``tau_new`` [s], fold it in if accepted; returns ``tau_hat`` [s]."""
        tau_new = float(tau_new)
        self.last_sample = tau_new
        reason = self._screen(tau_new)
        if reason is None and self._changed(tau_new):
            self.last_reason = None
            self.samples += 1
            return self.tau_hat
        if reason is None:
            reason = self._gate(tau_new)
        self.last_reason = reason
        if reason is not None:
            self.rejected += 1
            self.rejected_by[reason] += 1
            return self.tau_hat
        self.samples += 1
        self._n += 1
        self.tau_hat = self._fold(tau_new)
        return self.tau_hat

    def _screen(self, tau_new):
        if not math.isfinite(tau_new):
            return "non_finite"
        if tau_new < 0.0:
            return "negative"
        if tau_new > self.max_delay:
            return "above_max"
        return None

    def _sigma(self, ref):
        """1.4826 MAD of the samples ``ref`` and their median (0, nan when there are none)."""
        if not ref:
            return 0.0, math.nan
        med = median(ref)      # plain Python: twice per loop-back on <= 50 floats, faster than numpy
        return _MAD_TO_SIGMA * median([abs(a - med) for a in ref]), med

    def _gate(self, tau_new):
        outlier = False
        if self.outlier_k > 0.0 and self._reference and len(self._reference) >= self.outlier_min_samples:
            sigma, med = self._sigma(self._reference)
            outlier = abs(tau_new - med) > self.outlier_k * max(sigma, self.outlier_floor)
        self._reference.append(tau_new)
        self._since_change += 1
        return "outlier" if outlier else None

    def _changed(self, tau_new):
        """The change detector (module docstring); True when it restarted the estimate."""
        if not self.change_detection:
            return False
        recent = self._recent
        recent.append(tau_new)
        if self._n == 0 or len(recent) < recent.maxlen:
            return False        # nothing to change from yet: the first sample starts the estimate
        offs = [x - self.tau_hat for x in recent]
        floor = self.change_floor
        if not (all(o > floor for o in offs) or all(o < -floor for o in offs)):
            return False        # the threshold is never below the floor: no need for sigma
        # sigma of the samples since the last change only: that change's own samples (a queue
        # draining: a ramp) say nothing about the jitter; until there are enough, the floor
        n = min(self._since_change, len(self._reference))
        sigma = self._sigma(list(self._reference)[-n:])[0] if n >= max(3, self.outlier_min_samples) else 0.0
        threshold = max(self.change_k * sigma, floor)
        if not (all(o > threshold for o in offs) or all(o < -threshold for o in offs)):
            return False
        values = list(recent)
        before = self.tau_hat
        self.tau_hat = median(values)
        self._n = len(values)
        self._restart(values)
        recent.clear()
        self._reference.clear()
        self._reference.extend(values)
        self._since_change = 0
        self.changes += 1
        self.last_change = (before, self.tau_hat)
        return True

    def _fold(self, tau_new):
        raise NotImplementedError

    def _restart(self, values):
        """After a change: what a method keeps besides ``tau_hat`` (already their median)."""

    def status(self):
        """Counters and state as a flat dict (for diagnostics)."""
        d = {"method": self.method, "tau_hat": self.tau_hat, "samples": self.samples,
             "rejected": self.rejected, "changes": self.changes}
        d.update(("rejected_" + k, v) for k, v in self.rejected_by.items())
        return d


class CumulativeDelayEstimator(DelayEstimator):
    """Paper eq. 5: the cumulative mean of all accepted samples."""

    method = "cumulative"

    def _fold(self, tau_new):
        # eq. 5: tau_hat(k+1) = tau_hat(k) + (tau_new - tau_hat(k)) / (k + 1), k samples before
        # (k counts from the last change, if the detector restarted the mean)
        return self.tau_hat + (tau_new - self.tau_hat) / self._n


class EwmaDelayEstimator(DelayEstimator):
    """Exponentially weighted mean with weight ``weight`` on the newest sample."""

    method = "ewma"

    def __init__(self, weight=0.05, **kw):
        super().__init__(**kw)
        self.weight = float(weight)

    def _fold(self, tau_new):
        if self._n == 1:
            return tau_new
        return self.tau_hat + self.weight * (tau_new - self.tau_hat)


class WindowDelayEstimator(DelayEstimator):
    """Mean of the last ``window`` accepted samples (a true moving average)."""

    method = "window"

    def __init__(self, window=60, **kw):
        super().__init__(**kw)
        self._window = collections.deque(maxlen=int(window))

    def _fold(self, tau_new):
        self._window.append(tau_new)
        return math.fsum(self._window) / len(self._window)

    def _restart(self, values):
        self._window.clear()
        self._window.extend(values)


_CLASSES = {"cumulative": CumulativeDelayEstimator, "ewma": EwmaDelayEstimator,
            "window": WindowDelayEstimator}


def make_delay_estimator(cfg=None):
    """The estimator a DelayConfig (``state_estimator/delay`` of config/estimator.yaml, or its
    mapping; None: defaults) describes; only the chosen method's own key (``ewma_weight`` or
    ``window``) is used."""
    c = typed(DelayConfig, cfg)
    common = dict(prior=c.prior, max_delay=c.max_delay, outlier_k=c.outlier_k, outlier_history=c.outlier_history,
                  outlier_min_samples=c.outlier_min_samples, outlier_floor=c.outlier_floor,
                  change_detection=c.change_detection, change_samples=c.change_samples, change_k=c.change_k,
                  change_floor=c.change_floor)
    specific = {"cumulative": {}, "ewma": {"weight": c.ewma_weight}, "window": {"window": c.window}}[c.method]
    return _CLASSES[c.method](**common, **specific)
