"""Gaussian fields and their analytic gradients (eq. 37-40)."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from abm.fields import (
    gaussian_field,
    gaussian_gradient,
    max_gradient_norm,
    robot_amplitude,
    summed_gradient,
    target_amplitude,
    unit_vector,
)

coords = st.floats(-50, 50, allow_nan=False)


def test_field_is_the_papers_product_of_gaussians():
    # eq. (37): K e^{-(x-X)^2/2s^2} e^{-(y-Y)^2/2s^2}
    k, s = target_amplitude(20.0), 20.0
    val = gaussian_field(np.array([3.0, -4.0]), np.array([[1.0, 2.0]]), s, k)[0]
    want = k * math.exp(-0.5 * 4 / s**2) * math.exp(-0.5 * 36 / s**2)
    assert math.isclose(val, want, rel_tol=1e-14)
    assert math.isclose(target_amplitude(20.0), 100 / (20 * math.sqrt(2 * math.pi)))
    assert math.isclose(robot_amplitude(4.0), 1 / (4 * math.sqrt(2 * math.pi)))


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    pts, src = rng.normal(size=(7, 2)) * 5, rng.normal(size=(4, 2)) * 5
    g = gaussian_gradient(pts, src, 4.0, 1.3)
    h = 1e-6
    for axis in range(2):
        e = np.zeros(2)
        e[axis] = h
        fd = (gaussian_field(pts + e, src, 4.0, 1.3) - gaussian_field(pts - e, src, 4.0, 1.3)) / (
            2 * h
        )
        np.testing.assert_allclose(g[..., axis], fd, atol=1e-9)


def test_gradient_is_zero_at_the_source_and_points_uphill():
    src = np.array([[2.0, 1.0]])
    assert np.all(gaussian_gradient(src, src, 4.0, 1.0) == 0.0)
    g = gaussian_gradient(np.array([[0.0, 1.0]]), src, 4.0, 1.0)[0, 0]
    assert g[0] > 0 and g[1] == 0.0


def test_largest_gradient_is_reached_one_sigma_away():
    r = np.linspace(0, 20, 20001)
    pts = np.stack([r, np.zeros_like(r)], axis=1)
    norms = np.linalg.norm(gaussian_gradient(pts, np.zeros((1, 2)), 4.0, 0.7)[:, 0], axis=1)
    assert math.isclose(norms.max(), max_gradient_norm(0.7, 4.0), rel_tol=1e-8)
    assert math.isclose(r[norms.argmax()], 4.0, abs_tol=1e-3)


def test_summed_gradient_with_weights_selects_sources():
    pts = np.array([[0.0, 0.0], [1.0, 1.0]])
    src = np.array([[1.0, 0.0], [0.0, 3.0], [5.0, 5.0]])
    full = gaussian_gradient(pts, src, 4.0, 1.0)
    w = np.array([1.0, 0.0, 1.0])
    np.testing.assert_allclose(summed_gradient(pts, src, 4.0, 1.0, w), full[:, [0, 2]].sum(1))


@given(arrays(float, (5, 2), elements=coords), arrays(float, (3, 2), elements=coords))
def test_fields_and_gradients_are_finite(pts, src):
    assert np.all(np.isfinite(gaussian_gradient(pts, src, 4.0, 1.0)))
    assert np.all(np.isfinite(gaussian_field(pts, src, 0.5, 10.0)))


@given(arrays(float, (6, 2), elements=coords))
def test_unit_vector_is_unit_or_zero(v):
    u = unit_vector(v)
    n = np.linalg.norm(u, axis=1)
    assert np.all(np.isfinite(u))
    nonzero = np.hypot(v[:, 0], v[:, 1]) > 0
    np.testing.assert_allclose(n[nonzero], 1.0, rtol=1e-12)
    assert np.all(u[~nonzero] == 0.0)
