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
    with pytest.raises(ValueError, match="unknown trajectory shape"):
        make_shape({"shape": "spiral"})
