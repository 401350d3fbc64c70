"""Statistics of the link models: delay mean/jitter, loss rate and bursts, duplication, order, outages."""
import math
import os
import random
import statistics

import pytest

from paced5g_sim.link import Channel, channels, load_profile
from paced5g_sim.link_delay import make_delay
from paced5g_sim.link_loss import GilbertElliottLoss, Outages, make_loss
from paced5g_sim.link_stats import Histogram
from paced5g_sim.paths import config_dir

N = 20000


def draws(cfg, n=N, seed=3):
    m = make_delay(cfg, random.Random(seed))
    return [m.draw() for _ in range(n)]


@pytest.mark.parametrize("model", ["normal", "lognormal", "shifted_gamma"])
def test_delay_distributions_have_the_configured_mean_and_jitter(model):
    d = draws({"model": model, "mean": 0.031, "jitter": 0.005, "min": 0.015})
    assert statistics.mean(d) == pytest.approx(0.031, rel=0.01)
    assert statistics.pstdev(d) == pytest.approx(0.005, rel=0.04)
    assert min(d) >= 0.015


def test_lognormal_and_gamma_are_right_skewed_normal_is_not():
    def skew(x):
        m, s = statistics.mean(x), statistics.pstdev(x)
        return sum(((v - m) / s) ** 3 for v in x) / len(x)

    base = {"mean": 0.031, "jitter": 0.005, "min": 0.02}
    assert skew(draws(dict(base, model="lognormal"))) > 0.5
    assert skew(draws(dict(base, model="shifted_gamma"))) > 0.5
    assert abs(skew(draws(dict(base, model="normal", min=0.0)))) < 0.1


def test_correlated_jitter_has_the_configured_lag_one_autocorrelation():
    d = draws({"model": "normal", "mean": 0.03, "jitter": 0.004, "correlation": 0.9})
    m = statistics.mean(d)
    num = sum((a - m) * (b - m) for a, b in zip(d, d[1:]))
    den = sum((a - m) ** 2 for a in d)
    assert num / den == pytest.approx(0.9, abs=0.02)
    assert statistics.pstdev(d) == pytest.approx(0.004, rel=0.1)


def test_constant_delay_and_trace_replay(tmp_path):
    assert set(draws({"model": "constant", "value": 0.03}, 100)) == {0.03}
    p = tmp_path / "trace.csv"
    p.write_text("seq,delay_ms\n1,30.5\n2,\n3,nan\n4,41\n")
    m = make_delay({"model": "trace", "file": str(p), "column": "delay_ms", "unit": "ms"}, None)
    assert [m.draw() for _ in range(6)] == [0.0305, None, None, 0.041, 0.0305, None]
    m = make_delay({"model": "trace", "file": "trace.csv", "column": "delay_ms", "unit": "ms", "loop": False},
                   None, base_dir=str(tmp_path))
    assert [m.draw() for _ in range(5)][-1] is None
    ch = Channel({"delay": {"model": "trace", "file": str(p), "column": "delay_ms", "unit": "ms"}})
    out = ch.simulate([0.0, 0.01, 0.02, 0.03])
    assert [round(dep, 6) for dep, _, _ in out] == [0.0305, 0.071]
    assert ch.stats.c["dropped_loss"] == 2


def test_bernoulli_loss_rate():
    ch = Channel({"loss": {"model": "bernoulli", "p": 0.05}}, seed=5)
    ch.simulate([i * 0.001 for i in range(N)])
    rate = ch.stats.c["dropped_loss"] / N
    assert rate == pytest.approx(0.05, abs=3 * math.sqrt(0.05 * 0.95 / N))


def bursts(lost):
    out, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            out.append(run)
            run = 0
    return out


def test_gilbert_elliott_loss_rate_and_burst_length():
    m = make_loss({"model": "gilbert_elliott", "rate": 0.04, "mean_burst": 4}, random.Random(9))
    lost = [m.lost() for _ in range(200000)]
    assert sum(lost) / len(lost) == pytest.approx(0.04, rel=0.08)
    assert statistics.mean(bursts(lost)) == pytest.approx(4.0, rel=0.08)
    # Bernoulli losses at the same rate come in bursts of ~1 / (1 - p): the models differ
    b = make_loss({"model": "bernoulli", "p": 0.04}, random.Random(9))
    assert statistics.mean(bursts([b.lost() for _ in range(200000)])) < 1.1


def test_gilbert_elliott_explicit_transition_probabilities():
    ge = GilbertElliottLoss(random.Random(1), p_gb=0.01, p_bg=0.2, loss_good=0.0, loss_bad=0.5)
    assert ge.rate == pytest.approx(0.5 * 0.01 / 0.21)
    lost = [ge.lost() for _ in range(200000)]
    assert sum(lost) / len(lost) == pytest.approx(ge.rate, rel=0.1)


def test_duplication_rate_and_copies():
    ch = Channel({"delay": {"model": "constant", "value": 0.01}, "duplicate": 0.1}, seed=2)
    out = ch.simulate([i * 0.001 for i in range(N)])
    dup = ch.stats.c["duplicated"]
    assert dup / N == pytest.approx(0.1, abs=3 * math.sqrt(0.09 / N))
    assert len(out) == N + dup == ch.stats.c["delivered"]


def independent_reorder_count(out):
    top, n = -1, 0
    for _, seq, _ in out:
        if seq < top:
            n += 1
        top = max(top, seq)
    return n


def test_reordering_follows_the_drawn_delays():
    cfg = {"delay": {"model": "normal", "mean": 0.03, "jitter": 0.01}, "reorder": True}
    arrivals = [i * 0.002 for i in range(5000)]
    out = Channel(cfg, seed=4).simulate(arrivals)
    # departure = arrival + the drawn delay, exactly: replay the same draws
    ref = make_delay(dict(cfg["delay"]), random.Random("paced5g-link/4/up/delay"))
    assert [dep for dep, _, _ in sorted(out, key=lambda o: o[1])] == pytest.approx(
        [t + ref.draw() for t in arrivals])
    ch = Channel(cfg, seed=4)
    out = ch.simulate(arrivals)
    assert ch.stats.c["reordered"] == independent_reorder_count(out) > 500
    # FIFO: the same jitter never reorders, and a datagram never leaves before its own delay
    ch = Channel(dict(cfg, reorder=False), seed=4)
    out = ch.simulate(arrivals)
    assert ch.stats.c["reordered"] == 0 and [s for _, s, _ in out] == list(range(len(arrivals)))
    assert all(dep >= t for dep, _, t in out)
    held = sum(1 for (a, _, _), (b, _, _) in zip(out, out[1:]) if b == a)
    assert ch.stats.c["held_in_order"] == held > 100 and ch.stats.c["delayed"] == len(out)


def test_outages_drop_everything_in_their_window():
    ch = Channel({"delay": {"model": "constant", "value": 0.05},
                  "outages": [{"start": 1.0, "duration": 2.0}, {"start": 5.0, "duration": 0.5, "period": 2.0}]})
    out = ch.simulate([i * 0.01 for i in range(1000)])
    in_window = Outages([{"start": 1.0, "duration": 2.0}, {"start": 5.0, "duration": 0.5, "period": 2.0}]).active
    assert not any(in_window(dep) or in_window(t) for dep, _, t in out)
    assert any(3.0 <= dep < 3.1 for dep, _, _ in out)          # back right after the outage
    c = ch.stats.c
    # windows [1, 3), [5, 5.5), [7, 7.5), [9, 9.5): arrivals inside, plus the 5 (50 ms at 100 Hz)
    # just before each whose departure would fall inside
    assert c["dropped_outage"] == 1000 - len(out) == (200 + 5) + 3 * (50 + 5)


def test_seeded_reproducible_and_directions_independent():
    prof = load_profile("stress")
    arr = [i * 0.003 for i in range(3000)]
    a = [o[0] for o in channels(prof, seed=11)[0].simulate(arr)]
    b = [o[0] for o in channels(prof, seed=11)[0].simulate(arr)]
    c = [o[0] for o in channels(prof, seed=12)[0].simulate(arr)]
    d = [o[0] for o in channels(prof, seed=11)[1].simulate(arr)]
    assert a == b and a != c and a != d


def test_stats_histogram_and_quantiles():
    ch = Channel({"delay": {"model": "shifted_gamma", "mean": 0.031, "jitter": 0.005, "min": 0.022}}, seed=1)
    ch.simulate([i * 0.01 for i in range(5000)])
    s = ch.stats.as_dict()
    assert sum(s["histogram_counts"]) + s["histogram_overflow"] == s["delivered"] == 5000
    assert len(s["histogram_edges"]) == len(s["histogram_counts"]) + 1
    assert s["delay_mean"] == pytest.approx(0.031, rel=0.02) and s["delivery_error_max"] == 0.0
    h = Histogram(0.0, 1.0, 10)
    for x in (0.05, 0.15, 0.15, 0.95, 2.0):
        h.add(x)
    assert (h.quantile(0.2), h.quantile(0.6), h.quantile(0.8), h.quantile(1.0)) == pytest.approx(
        (0.1, 0.2, 1.0, math.inf))


def test_every_shipped_profile_loads():
    names = sorted(f[:-5] for f in os.listdir(os.path.join(config_dir(), "link_profiles")) if f.endswith(".yaml"))
    assert {"default", "sa_edge", "nsa_commercial", "cloud"} <= set(names)
    for n in names:
        up, down = channels(load_profile(n))
        assert up.name == "up" and down.name == "down"


def loop_delay(profile, seconds=120.0, seed=1):
    """Mean link part of the closed loop under mission-like traffic: a 30 Hz command goes down,
    comes straight back up among 2 x 100 Hz odometry. Returns (mean down + up delay, loss)."""
    up, down = channels(load_profile(profile), seed)
    cmds = [i / 30.0 for i in range(int(seconds * 30))]
    odo = [i / 100.0 + 0.0003 for i in range(int(seconds * 100))]
    down_out = {seq: dep for dep, seq, _ in down.simulate(cmds)}
    back = sorted([(dep, "cmd", seq) for seq, dep in down_out.items()] +
                  [(t, "odo", -1) for t in odo] + [(t + 0.0001, "odo", -1) for t in odo])
    got = up.simulate([t for t, _, _ in back])
    loop, lost = [], 0
    by_seq = {seq: dep for dep, seq, _ in got}
    for i, (_, kind, cseq) in enumerate(back):
        if kind == "cmd":
            if i in by_seq:
                loop.append(by_seq[i] - cmds[cseq])
            else:
                lost += 1
    return statistics.mean(loop), statistics.pstdev(loop), 1.0 - len(loop) / len(cmds)


@pytest.mark.parametrize("profile, lo, hi", [("default", 0.060, 0.065), ("sa_edge", 0.050, 0.055),
                                              ("nsa_commercial", 0.060, 0.070), ("cloud", 0.120, 0.140)])
def test_profiles_give_the_intended_closed_loop_delay(profile, lo, hi):
    """The link's share of the loop; the edge's solve and the ROS hops add a few ms on top
    (default: ~62 ms here + ~5 ms = the paper's ~67 ms)."""
    mean, std, loss = loop_delay(profile)
    assert lo <= mean <= hi
    assert std > 0.003            # visible jitter
    assert loss < 0.02


@pytest.mark.parametrize("cfg", [{"model": "warp"}, {"model": "normal", "mean": 0.03},
                                 {"model": "normal", "mean": 0.03, "jitter": -1},
                                 {"model": "lognormal", "mean": 0.01, "jitter": 0.001, "min": 0.02},
                                 {"model": "shifted_gamma", "mean": 0.03, "jitter": 0.01, "correlation": 0.5},
                                 {"model": "normal", "mean": 0.03, "jitter": 0.01, "correlation": 1.0},
                                 {"model": "constant", "value": -0.01}])
def test_bad_delay_models_are_clear_errors(cfg):
    with pytest.raises(ValueError):
        make_delay(cfg, random.Random(1))


@pytest.mark.parametrize("cfg", [{"model": "bernoulli", "p": 1.5}, {"model": "gilbert_elliott", "rate": 0.1},
                                 {"model": "gilbert_elliott", "p_gb": 0.1}, {"model": "carrier_pigeon"}])
def test_bad_loss_models_are_clear_errors(cfg):
    with pytest.raises(ValueError):
        make_loss(cfg, random.Random(1))


def test_bad_channel_keys_are_errors():
    with pytest.raises(ValueError, match="unknown"):
        Channel({"delay": {"model": "constant", "value": 0.0}, "jitter": 3})
    with pytest.raises(ValueError):
        Channel({"outages": [{"start": 1.0}]})
