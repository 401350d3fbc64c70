import numpy as np
import pytest

from paced5g_control.trajectory import Circle, make_shape, sample_horizon


def test_paper_circle_matches_sample_index_formula():
    shape = make_shape({"shape": "circle", "z": 0.8})
    for k in (0, 1, 59, 600, 12345):
        p, _, _ = shape(k / 30.0)
        np.testing.assert_allclose(p, [np.sin(k / 600.0), np.cos(k / 600.0), 0.8], atol=1e-12)


def test_fast_circle_speed_and_derivatives():
    shape = make_shape({"shape": "fast_circle", "radius": 1.0, "speed": 0.5})
    h = 1e-5
    for t in (0.0, 1.3, 7.7):
        p, v, a = shape(t)
        assert np.linalg.norm(v) == pytest.approx(0.5)
        np.testing.assert_allclose(v, (shape(t + h)[0] - shape(t - h)[0]) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(a, (shape(t + h)[1] - shape(t - h)[1]) / (2 * h), atol=1e-6)


def test_horizon_has_n_plus_one_points_spaced_by_dt():
    shape = Circle(1.0, 0.5)
    p, v, a = sample_horizon(shape, 2.0, 0.1, 60)
    assert p.shape == v.shape == a.shape == (61, 3)
    np.testing.assert_allclose(p[10], shape(3.0)[0])


def test_unknown_shape_is_a_clear_error():
    with pytest.raises(ValueError, match="trajectory_generator.shape must be one of .*got 'spiral'"):
        make_shape({"shape": "spiral"})
    with pytest.raises(ValueError, match="unknown parameter"):
        make_shape({"shape": "circle", "radiuss": 2.0})   # a typo is no silent default


def _derivatives_match(shape, times, h=1e-5, atol=1e-5):
    for t in times:
        p, v, a = shape(t)
        np.testing.assert_allclose(v, (shape(t + h)[0] - shape(t - h)[0]) / (2 * h), atol=atol)
        np.testing.assert_allclose(a, (shape(t + h)[1] - shape(t - h)[1]) / (2 * h), atol=atol)


def test_figure_eight_crosses_itself_at_the_centre_with_consistent_derivatives():
    shape = make_shape({"shape": "figure_eight", "radius": 1.0, "speed": 0.5, "center": (0.5, -0.5), "z": 1.0})
    period = 2 * np.pi / 0.5
    np.testing.assert_allclose(shape(0.0)[0], [0.5, -0.5, 1.0], atol=1e-12)
    np.testing.assert_allclose(shape(period / 2)[0], [0.5, -0.5, 1.0], atol=1e-12)   # the crossing
    np.testing.assert_allclose(shape(period / 4)[0], [1.5, -0.5, 1.0], atol=1e-12)   # the right tip
    speeds = [np.linalg.norm(shape(t)[1]) for t in np.linspace(0, period, 200)]
    assert min(speeds) == pytest.approx(0.5 * np.sqrt(7) / 4, abs=1e-3)
    assert max(speeds) == pytest.approx(0.5 * np.sqrt(2), abs=1e-3)
    _derivatives_match(shape, (0.3, 2.0, 9.1))


def test_waypoints_pass_every_point_at_its_time_with_continuous_velocity():
    pts = [[0, 0, 0, 0.8], [2, 1, 0, 0.8], [4, 1, 1, 1.0], [5, 0, 1, 0.8]]
    shape = make_shape({"shape": "waypoints", "waypoints": pts})
    for t, x, y, z in pts:
        np.testing.assert_allclose(shape(t)[0], [x, y, z], atol=1e-12)
    for t in (2.0, 4.0):                        # C1 at the knots
        np.testing.assert_allclose(shape(t - 1e-9)[1], shape(t + 1e-9)[1], atol=1e-6)
    _derivatives_match(shape, (0.7, 2.5, 3.3, 4.6), h=1e-6, atol=1e-4)
    np.testing.assert_allclose(shape(-1.0)[0], [0, 0, 0.8])   # held before and after
    np.testing.assert_allclose(shape(9.0)[0], [0, 1, 0.8])
    assert np.all(shape(9.0)[1] == 0)


def test_waypoints_from_csv_with_header(tmp_path):
    f = tmp_path / "path.csv"
    f.write_text("t,x,y,z\n# comment\n0,0,1,0.8\n3,1,1,0.8\n6,1,0,0.5\n")
    shape = make_shape({"shape": "waypoints", "file": str(f)})
    np.testing.assert_allclose(shape(6.0)[0], [1, 0, 0.5])
    f.write_text("t,x,y,z\n0,0,1,0.8\n3,oops,1,0.8\n")
    with pytest.raises(ValueError, match="not a number"):
        make_shape({"shape": "waypoints", "file": str(f)})


@pytest.mark.parametrize("pts", [[[0, 0, 0, 0]], [[0, 0, 0, 0], [0, 1, 1, 1]], [[0, 0, 0], [1, 1, 1]]])
def test_bad_waypoints_are_a_clear_error(pts):
    with pytest.raises(ValueError, match="waypoint"):
        make_shape({"shape": "waypoints", "waypoints": pts})


def test_hold_keeps_the_first_point_then_runs_the_shape_from_its_start():
    base = make_shape({"shape": "fast_circle"})
    shape = make_shape({"shape": "fast_circle", "hold": 3.0})
    for t in (0.0, 1.0, 2.999):
        p, v, a = shape(t)
        np.testing.assert_allclose(p, base(0.0)[0])
        assert not v.any() and not a.any()
    for t in (3.0, 4.5):
        np.testing.assert_allclose(shape(t)[0], base(t - 3.0)[0])
    with pytest.raises(ValueError, match="hold"):
        make_shape({"shape": "hover", "hold": -1})
