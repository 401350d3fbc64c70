"""Loss models and scheduled outages of one direction of the emulated link (ROS-free).

``lost()`` decides one datagram; :class:`Outages` says whether the link is down at a time. Loss
models are configured like the delay models (a ``model`` key plus constructor arguments).
"""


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
