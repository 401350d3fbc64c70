import pytest

from paced5g_control.mpc_schedule import StepClock


def simulate(clock, arrivals, steps, step_time=0.004):
    """Event-driven run: arrivals are prediction times; returns (start, age of newest state)."""
    out, i = [], 0
    for _ in range(steps):
        earliest, latest = clock.window()
        while i < len(arrivals) and arrivals[i] <= earliest:
            i += 1
        # wait for the first arrival inside the window, else start at its end
        start = arrivals[i] if clock.max_wait > 0 and i < len(arrivals) and arrivals[i] <= latest else \
            (earliest if clock.max_wait == 0 else latest)
        newest = max(a for a in arrivals if a <= start)
        out.append((start, start - newest))
        clock.stepped(start + step_time)
    return out


def test_average_rate_is_exact_and_state_is_fresh():
    arrivals = [0.0013 + 0.01 * k for k in range(2000)]  # 100 Hz odometry
    timer = simulate(StepClock(1 / 30.0, 0.0, start=0.02), arrivals, 300)
    nudged = simulate(StepClock(1 / 30.0, 0.012, start=0.02), arrivals, 300)
    for run in (timer, nudged):
        rate = (len(run) - 1) / (run[-1][0] - run[0][0])
        assert rate == pytest.approx(30.0, abs=0.2)
    age_timer = sum(a for _, a in timer) / len(timer)
    age_nudged = sum(a for _, a in nudged) / len(nudged)
    assert age_timer > 0.003
    assert age_nudged < 1e-9
    assert max(s - (0.02 + k / 30.0) for k, (s, _) in enumerate(nudged)) <= 0.012 + 1e-9


def test_overrun_resynchronises_instead_of_bursting():
    c = StepClock(0.1, 0.0)
    c.stepped(0.5)            # the step due at 0 ended at 0.5: five periods late
    assert c.resyncs == 1 and c.next_due == pytest.approx(0.5)
    c.stepped(0.55)
    assert c.next_due == pytest.approx(0.6) and c.resyncs == 1


@pytest.mark.parametrize("period,wait", [(0.0, 0.0), (0.1, 0.1), (0.1, -0.01)])
def test_bad_parameters_are_refused(period, wait):
    with pytest.raises(ValueError):
        StepClock(period, wait)
