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
"""
import collections
import math

import numpy as np

from paced5g_control.params import DelayConfig, typed

REJECT_REASONS = ("non_finite", "negative", "above_max", "outlier")

_MAD_TO_SIGMA = 1.4826  # MAD of a normal distribution times this is its standard deviation


class DelayEstimator:
    """Screening and counters shared by the three methods; subclasses define ``_fold``.

    Build one with :func:`make_delay_estimator`: the settings are checked there (DelayConfig).
    """

    method = None

    def __init__(self, prior=0.0, max_delay=1.0, outlier_k=6.0, outlier_history=50,
                 outlier_min_samples=10, outlier_floor=0.01):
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

    def update(self, tau_new):
        """Screen one sample ``tau_new`` [s], fold it in if accepted; returns ``tau_hat`` [s]."""
        tau_new = float(tau_new)
        self.last_sample = tau_new
        reason = self._screen(tau_new)
        self.last_reason = reason
        if reason is not None:
            self.rejected += 1
            self.rejected_by[reason] += 1
            return self.tau_hat
        self.samples += 1
        self.tau_hat = self._fold(tau_new)
        return self.tau_hat

    def _screen(self, tau_new):
        if not math.isfinite(tau_new):
            return "non_finite"
        if tau_new < 0.0:
            return "negative"
        if tau_new > self.max_delay:
            return "above_max"
        ref = self._reference
        outlier = False
        if self.outlier_k > 0.0 and len(ref) >= self.outlier_min_samples:
            arr = np.fromiter(ref, dtype=float, count=len(ref))
            med = float(np.median(arr))
            scale = max(_MAD_TO_SIGMA * float(np.median(np.abs(arr - med))), self.outlier_floor)
            outlier = abs(tau_new - med) > self.outlier_k * scale
        ref.append(tau_new)
        return "outlier" if outlier else None

    def _fold(self, tau_new):
        raise NotImplementedError

    def status(self):
        """Counters and state as a flat dict (for diagnostics)."""
        d = {"method": self.method, "tau_hat": self.tau_hat, "samples": self.samples,
             "rejected": self.rejected}
        d.update(("rejected_" + k, v) for k, v in self.rejected_by.items())
        return d


class CumulativeDelayEstimator(DelayEstimator):
    """Paper eq. 5: the cumulative mean of all accepted samples."""

    method = "cumulative"

    def _fold(self, tau_new):
        # eq. 5: tau_hat(k+1) = tau_hat(k) + (tau_new - tau_hat(k)) / (k + 1), k samples before
        return self.tau_hat + (tau_new - self.tau_hat) / self.samples


class EwmaDelayEstimator(DelayEstimator):
    """Exponentially weighted mean with weight ``weight`` on the newest sample."""

    method = "ewma"

    def __init__(self, weight=0.05, **kw):
        super().__init__(**kw)
        self.weight = float(weight)

    def _fold(self, tau_new):
        if self.samples == 1:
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


_CLASSES = {"cumulative": CumulativeDelayEstimator, "ewma": EwmaDelayEstimator,
            "window": WindowDelayEstimator}


def make_delay_estimator(cfg=None):
    """The estimator a DelayConfig (``state_estimator/delay`` of config/estimator.yaml, or its
    mapping; None: defaults) describes; only the chosen method's own key (``ewma_weight`` or
    ``window``) is used."""
    c = typed(DelayConfig, cfg)
    common = dict(prior=c.prior, max_delay=c.max_delay, outlier_k=c.outlier_k, outlier_history=c.outlier_history,
                  outlier_min_samples=c.outlier_min_samples, outlier_floor=c.outlier_floor)
    specific = {"cumulative": {}, "ewma": {"weight": c.ewma_weight}, "window": {"window": c.window}}[c.method]
    return _CLASSES[c.method](**common, **specific)
