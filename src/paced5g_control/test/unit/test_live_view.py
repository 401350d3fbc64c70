"""live_view core: the newest finite input of each kind, drawn until it is max_age old."""
import math

import pytest

from paced5g_control.live_view import LiveView, LiveViewParams


def _view(**kw):
    return LiveView(LiveViewParams(**kw), r_s=0.2, r_d=0.1)


def test_newest_inputs_are_drawn_and_age_out():
    v = _view(max_age=1.0)
    v.on_plan([0.0, 0.0, 1.0, 0.1, 0.0, 1.0], now=10.0)
    v.on_reference([(0.0, 0.0, 1.0), (0.2, 0.0, 1.0)], now=10.0)
    v.on_obstacles([(2, (1.0, 0.0, 1.0), 0.05, True, "confirmed"), (3, (2.0, 0.0, 1.0), 0.0, False, "tentative")], now=10.2)
    v.on_drone((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0), now=10.4)
    f = v.frame(10.9)
    assert f.plan == [(0.0, 0.0, 1.0), (0.1, 0.0, 1.0)]
    assert len(f.reference) == 2 and f.drone.position == (0.0, 0.0, 1.0)
    assert [(o.id, o.active) for o in f.obstacles] == [(2, True), (3, False)]
    assert f.obstacles[0].radius == pytest.approx(0.35) and f.obstacles[1].radius == pytest.approx(0.3)
    f = v.frame(11.1)   # plan and reference are 1.1 s old: not drawn; obstacles 0.9 s, drone 0.7 s: drawn
    assert f.plan == [] and f.reference == [] and len(f.obstacles) == 2 and f.drone is not None
    f = v.frame(11.5)
    assert f.obstacles == [] and f.drone is None


def test_non_finite_or_malformed_input_is_counted_and_the_previous_stays():
    v = _view()
    v.on_plan([0.0, 0.0, 1.0], now=0.0)
    v.on_plan([0.0, math.nan, 1.0], now=0.1)
    v.on_plan([0.0, 1.0], now=0.1)                       # not rows of 3
    v.on_drone((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0), now=0.0)
    v.on_drone((0.0, 0.0, math.inf), (0.0, 0.0, 0.0, 1.0), now=0.1)
    v.on_drone((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 0.0), now=0.1)   # zero quaternion
    v.on_obstacles([(1, (0.0, math.nan, 1.0), 0.0, True, "confirmed"), (2, (0.0, 0.0, 1.0), -0.1, True, "x")], now=0.1)
    f = v.frame(0.2)
    assert v.rejected == 6
    assert f.plan == [(0.0, 0.0, 1.0)] and f.drone.position == (0.0, 0.0, 1.0) and f.obstacles == []


def test_bad_parameters_are_refused():
    for kw in ({"publish_rate": 0.0}, {"publish_rate": 100.0}, {"max_age": 0.0}, {"frame_id": ""}):
        with pytest.raises(ValueError):
            LiveViewParams(**kw).check()
    with pytest.raises(ValueError):
        LiveView(LiveViewParams(), r_s=-0.1, r_d=0.1)
