"""Tests of jpgpe.tasks.rastrigin: values, clipping, batching and the optimum constants."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jpgpe.tasks import rastrigin as ras


def _reference(x):
    """Plain-Python Rastrigin of one point (clipped), for comparison."""
    total = 10.0 * len(x)
    for xi in x:
        xi = min(max(xi, -5.12), 5.12)
        total += xi * xi - 10.0 * math.cos(2.0 * math.pi * xi)
    return total


def test_hand_computed_values():
    pts = jnp.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.5], [1.0, -2.0], [5.12, 0.0]])
    # 0; 1 + 10 - 10 = 1; 2 * (0.25 + 10 + 10) = 40.5; 1 + 4 = 5; 5.12^2 - 10 cos(10.24 pi) + 10
    expected = [0.0, 1.0, 40.5, 5.0, 5.12**2 - 10 * math.cos(2 * math.pi * 5.12) + 10]
    np.testing.assert_allclose(np.asarray(ras.rastrigin(pts)), expected, rtol=1e-6, atol=1e-5)


def test_matches_reference_on_random_points():
    rng = np.random.default_rng(0)
    x = rng.uniform(-8, 8, size=(50, 7))
    got = np.asarray(ras.rastrigin(jnp.asarray(x, jnp.float32)))
    want = np.array([_reference(list(row)) for row in x])
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("dtype,tol", [(jnp.float32, 3e-7), (jnp.float64, 1e-14)])
def test_cos_2pi_against_float64_libm(dtype, tol):
    """The polynomial cos(2πx) vs numpy's cos in float64, over the box and beyond, incl. the
    half-integers where the period reduction switches; also its derivative via jax.grad."""
    with jax.enable_x64(dtype == jnp.float64):
        x = np.concatenate([np.linspace(-6.0, 6.0, 200_001), np.arange(-12, 13) / 2.0,
                            np.arange(-12, 13) / 2.0 + 1e-7, np.array([0.25, -0.75, 1e-30])])
        x = np.asarray(x, dtype)  # the points as the dtype holds them
        got = np.asarray(ras.cos_2pi(jnp.asarray(x)), np.float64)
        np.testing.assert_allclose(got, np.cos(2 * np.pi * x.astype(np.float64)), rtol=0, atol=tol)
        grad = jax.vmap(jax.grad(ras.cos_2pi))(jnp.asarray(x[::1000]))
        want = -2 * np.pi * np.sin(2 * np.pi * x[::1000].astype(np.float64))
        np.testing.assert_allclose(np.asarray(grad, np.float64), want, rtol=0, atol=2e3 * tol)
    # more accurate than the textbook float32 form, whose argument 2πx is rounded first
    x32 = np.linspace(-5.12, 5.12, 100_001, dtype=np.float32)
    exact = np.cos(2 * np.pi * x32.astype(np.float64))
    err_fast = np.abs(np.asarray(ras.cos_2pi(jnp.asarray(x32)), np.float64) - exact).max()
    err_text = np.abs(np.asarray(jnp.cos(2 * jnp.pi * jnp.asarray(x32)), np.float64) - exact).max()
    assert err_fast < err_text


def test_fast_and_reference_rastrigin_agree():
    x = jax.random.uniform(jax.random.key(0), (64, 200), minval=-6.0, maxval=6.0)
    np.testing.assert_allclose(ras.rastrigin(x), ras.rastrigin_reference(x), rtol=2e-6)


def test_clipping_to_box():
    inside = jnp.array([[5.12, -5.12, 3.0]])
    outside = jnp.array([[7.0, -100.0, 3.0]])
    np.testing.assert_allclose(ras.rastrigin(outside), ras.rastrigin(inside), rtol=1e-7)


def test_shapes_and_jit_vmap():
    x = jnp.zeros((4, 3, 10))
    assert ras.rastrigin(x).shape == (4, 3)
    assert ras.rastrigin(jnp.zeros(10)).shape == ()
    pop = jax.random.uniform(jax.random.PRNGKey(1), (16, 20), minval=-5.12, maxval=5.12)
    np.testing.assert_allclose(jax.jit(ras.rastrigin)(pop), ras.rastrigin(pop), rtol=1e-6)
    np.testing.assert_allclose(jax.vmap(ras.rastrigin)(pop[:, None, :])[:, 0],
                               ras.rastrigin(pop), rtol=1e-6)


def test_minimum_is_zero_at_origin():
    assert float(ras.rastrigin(jnp.zeros((1, 200)))[0]) == pytest.approx(ras.MIN_VALUE, abs=1e-4)
    assert ras.reach_threshold(200, maximize=False) == pytest.approx(0.001 * 200 * ras.MAX_1D)


def _g(x):
    return x * x - 10.0 * np.cos(2 * np.pi * x) + 10.0


def test_max_constant_by_dense_grid():
    # Independent of the Newton iteration that produced the constants: a dense grid.
    x = np.linspace(-5.12, 5.12, 4_000_001)
    v = _g(x)
    i = int(np.argmax(v))
    assert abs(abs(x[i]) - ras.ARGMAX_1D) < 5e-6
    assert v[i] == pytest.approx(ras.MAX_1D, abs=1e-8)
    assert v.max() <= ras.MAX_1D + 1e-12
    # The bound is not the maximiser (the paper: maxima close to but not at the bound).
    assert _g(5.12) < ras.MAX_1D - 10


def test_max_constant_by_newton_and_bisection():
    # Stationary point of g by bisection on g'(x) = 2x + 20 pi sin(2 pi x) in [4.4, 4.6].
    lo, hi = 4.4, 4.6
    dg = lambda x: 2 * x + 20 * np.pi * np.sin(2 * np.pi * x)
    assert dg(lo) * dg(hi) < 0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if dg(lo) * dg(mid) <= 0:
            hi = mid
        else:
            lo = mid
    assert 0.5 * (lo + hi) == pytest.approx(ras.ARGMAX_1D, abs=1e-12)
    assert _g(0.5 * (lo + hi)) == pytest.approx(ras.MAX_1D, rel=1e-14)
    # Second derivative negative: it is a maximum.
    assert 2 + 40 * np.pi**2 * np.cos(2 * np.pi * ras.ARGMAX_1D) < 0
    assert ras.MAX_1D == pytest.approx(40.35329, abs=1e-5)


def test_nd_maximum_and_fraction():
    for n in (1, 20, 200, 2000):
        assert ras.rastrigin_max(n) == pytest.approx(n * ras.MAX_1D)
    assert ras.rastrigin_max(200) == pytest.approx(8070.658, abs=1e-3)
    x = ras.rastrigin_argmax(200, signs=np.where(np.arange(200) % 3, 1.0, -1.0))
    x64 = np.asarray(x, np.float64)
    assert _g(x64).sum() == pytest.approx(ras.rastrigin_max(200), rel=1e-12)
    assert float(ras.rastrigin(x[None])[0]) == pytest.approx(ras.rastrigin_max(200), rel=1e-5)
    assert ras.fraction_of_optimum(ras.rastrigin_max(200), 200) == pytest.approx(1.0)
    assert ras.fraction_of_optimum(0.0, 200, maximize=False) == pytest.approx(1.0)
    assert ras.fraction_of_optimum(0.0, 200) == pytest.approx(0.0)
    q = ras.fraction_of_optimum(np.array([0.0, 4035.329019383896]), 100)
    np.testing.assert_allclose(q, [0.0, 1.0])
    assert ras.reach_threshold(200) == pytest.approx(0.999 * 8070.658, abs=1e-2)


def test_corner_value_is_0_7168_of_max():
    # REFERENCE.md: unimodal methods stall at the corner x_i = +-5.12, 0.7168 of the maximum.
    corner = jnp.full((1, 200), 5.12)
    q = ras.fraction_of_optimum(float(ras.rastrigin(corner)[0]), 200)
    assert q == pytest.approx(0.7168, abs=1e-4)
