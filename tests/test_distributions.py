"""The mixture distribution against independent references: autodiff and sample moments."""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from jpgpe import distributions as dist
from jpgpe.distributions import Mixture


def random_mixture(seed: int, n: int, k: int, dtype=jnp.float64) -> Mixture:
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.05, 1.0, (k, n))
    return Mixture(
        weights=jnp.asarray(w / w.sum(0), dtype),
        means=jnp.asarray(rng.normal(0, 2, (k, n)), dtype),
        stds=jnp.asarray(rng.uniform(0.3, 2.0, (k, n)), dtype),
    )


_auto_grad = jax.jit(jax.grad(dist.log_prob))
_closed_grad = jax.jit(dist.log_prob_grads)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), shape=st.sampled_from([(1, 1), (4, 3), (3, 10)]))
def test_closed_form_gradients_match_autodiff(seed, shape):
    """Eq. 9/11 against jax.grad of the log-density (Eq. 10), in float64."""
    n, k = shape
    with jax.enable_x64(True):
        mix = random_mixture(seed, n, k)
        theta = jnp.asarray(np.random.default_rng(seed + 1).normal(0, 2, n))
        auto = _auto_grad(mix, theta)
        closed = _closed_grad(mix, theta)
        np.testing.assert_allclose(closed.means, auto.means, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(closed.stds, auto.stds, rtol=1e-9, atol=1e-12)
        # The exact π derivative (π unconstrained) is N_ik / p_i = l_ik / π_ik ...
        np.testing.assert_allclose(closed.weights, auto.weights, rtol=1e-9, atol=1e-12)
        # ... and the paper's ∇_π = l_ik is π_ik times it.
        resp = dist.responsibilities(mix, theta)
        np.testing.assert_allclose(resp, mix.weights * auto.weights, rtol=1e-9, atol=1e-12)


def test_unimodal_gradients_are_eq9():
    with jax.enable_x64(True):
        mix = random_mixture(3, 5, 1)
        theta = jnp.linspace(-1, 1, 5)
        g = dist.log_prob_grads(mix, theta)
        mu, sd = mix.means[0], mix.stds[0]
        np.testing.assert_allclose(g.means[0], (theta - mu) / sd**2, rtol=1e-12)
        np.testing.assert_allclose(g.stds[0], ((theta - mu) ** 2 - sd**2) / sd**3, rtol=1e-12)


def test_log_prob_matches_numpy_reference():
    with jax.enable_x64(True):
        mix = random_mixture(5, 4, 3)
        theta = np.array([0.3, -1.0, 2.5, 0.0])
        w, m, s = (np.asarray(x) for x in mix)
        dens = w * np.exp(-0.5 * ((theta - m) / s) ** 2) / (s * math.sqrt(2 * math.pi))
        np.testing.assert_allclose(dist.log_prob(mix, jnp.asarray(theta)), np.log(dens.sum(0)).sum(), rtol=1e-12)


def test_component_frequencies_follow_weights():
    mix = random_mixture(7, 3, 4, jnp.float32)
    comps = np.asarray(dist.choose_components(jax.random.key(0), mix, 200_000))
    for i in range(3):
        freq = np.bincount(comps[:, i], minlength=4) / comps.shape[0]
        # 5 standard errors of a binomial proportion
        se = np.sqrt(np.asarray(mix.weights[:, i]) * (1 - np.asarray(mix.weights[:, i])) / comps.shape[0])
        assert np.all(np.abs(freq - np.asarray(mix.weights[:, i])) < 5 * se + 1e-6)


def test_samples_match_mixture_moments():
    mix = random_mixture(11, 3, 3, jnp.float32)
    theta, _ = dist.sample(jax.random.key(1), mix, 400_000)
    theta = np.asarray(theta, np.float64)
    mean, var = np.asarray(dist.mixture_mean(mix)), np.asarray(dist.mixture_variance(mix))
    se = np.sqrt(var / theta.shape[0])
    assert np.all(np.abs(theta.mean(0) - mean) < 5 * se)
    assert np.all(np.abs(theta.var(0) / var - 1) < 0.02)


def test_component_samples_are_gaussian_with_its_moments():
    mix = random_mixture(13, 2, 3, jnp.float32)
    theta, comps = dist.sample(jax.random.key(2), mix, 300_000)
    theta, comps = np.asarray(theta), np.asarray(comps)
    for k in range(3):
        sel = theta[comps[:, 0] == k, 0]
        assert abs(sel.mean() - float(mix.means[k, 0])) < 5 * float(mix.stds[k, 0]) / np.sqrt(len(sel))
        assert abs(sel.std() / float(mix.stds[k, 0]) - 1) < 0.03


def test_symmetric_pairs_are_exactly_symmetric_about_chosen_mean():
    mix = random_mixture(17, 6, 4, jnp.float32)
    centers, eps, comps = dist.sample_symmetric(jax.random.key(3), mix, 1000)
    chosen = np.take_along_axis(np.asarray(mix.means), np.asarray(comps), axis=0)
    np.testing.assert_array_equal(np.asarray(centers), chosen)
    plus, minus = np.asarray(centers + eps), np.asarray(centers - eps)
    np.testing.assert_allclose((plus + minus) / 2, chosen, rtol=0, atol=1e-6)
    chosen_std = np.take_along_axis(np.asarray(mix.stds), np.asarray(comps), axis=0)
    z = np.asarray(eps) / chosen_std
    assert abs(z.mean()) < 0.05 and abs(z.std() - 1) < 0.05


@pytest.mark.parametrize("k", [5, 10])
def test_initial_mixture_is_near_uniform_over_interval(k):
    low, high = -5.12, 5.12
    with jax.enable_x64(True):
        mix = dist.uniform_mixture(jax.random.key(0), 1, k, low, high)
        np.testing.assert_allclose(mix.weights.sum(0), 1.0)
        cell = (high - low) / k
        inner = jnp.linspace(low + 2 * cell, high - 2 * cell, 101)
        dens = jax.vmap(lambda x: jnp.exp(dist.log_prob(mix, x[None])))(inner)
        dens = np.asarray(dens)
        assert dens.max() / dens.min() - 1 < 2e-3  # flat away from the edges
        assert np.all(np.abs(dens * (high - low) - 1) < 0.01)


def test_unimodal_initial_mean_is_uniform_in_interval():
    mixes = jax.vmap(lambda key: dist.uniform_mixture(key, 50, 1, -2.0, 6.0))(
        jax.random.split(jax.random.key(0), 40)
    )
    m = np.asarray(mixes.means)
    assert m.min() >= -2.0 and m.max() <= 6.0
    assert abs(m.mean() - 2.0) < 0.1 and abs(m.std() - 8 / np.sqrt(12)) < 0.1


def test_center_takes_heaviest_component():
    mix = random_mixture(19, 5, 3, jnp.float32)
    best = np.argmax(np.asarray(mix.weights), axis=0)
    expected = np.asarray(mix.means)[best, np.arange(5)]
    np.testing.assert_array_equal(np.asarray(dist.center(mix)), expected)


def test_sample_is_the_plus_side_of_sample_symmetric():
    """``sample`` draws θ⁺ = μ + ε of ``sample_symmetric`` with the same key (K = 1 and K > 1),
    so a baseline run and a symmetric run of one seed share their noise."""
    for k in (1, 3):
        mix = random_mixture(k, 4, k, jnp.float32)
        theta, comps = jax.jit(dist.sample, static_argnums=2)(jax.random.key(5), mix, 6)
        centers, eps, comps_sym = jax.jit(dist.sample_symmetric, static_argnums=2)(
            jax.random.key(5), mix, 6)
        np.testing.assert_allclose(np.asarray(theta), np.asarray(centers + eps), rtol=1e-6)
        np.testing.assert_array_equal(np.asarray(comps), np.asarray(comps_sym))


def test_sample_symmetric_draws_choice_and_noise_from_one_uniform_call():
    """K > 1: v = U(−1, 1) of shape (2, P, n) from the key; the component is the first k
    whose cumulative weight exceeds (v₀ + 1)/2 (NumPy's searchsorted), ε = σ_k √2 erf⁻¹(v₁)
    (SciPy's erfinv). Pins the random stream behind every committed seed."""
    from scipy.special import erfinv
    mix = random_mixture(2, 5, 3, jnp.float32)
    centers, eps, comps = jax.jit(dist.sample_symmetric, static_argnums=2)(jax.random.key(7), mix, 4)
    v = np.asarray(jax.random.uniform(jax.random.key(7), (2, 4, 5), jnp.float32,
                                      minval=np.nextafter(np.float32(-1), np.float32(0)),
                                      maxval=1.0), np.float64)
    w = np.asarray(mix.weights, np.float64)
    cdf = np.cumsum(w, 0)
    want = np.array([[np.searchsorted(cdf[:, i], 0.5 * (v[0, p, i] + 1.0) * cdf[-1, i], "right")
                      for i in range(5)] for p in range(4)]).clip(max=2)
    np.testing.assert_array_equal(np.asarray(comps), want)
    pick = lambda leaf: np.take_along_axis(np.asarray(leaf), want, 0)  # noqa: E731
    np.testing.assert_array_equal(np.asarray(centers), pick(mix.means))
    np.testing.assert_allclose(np.asarray(eps), pick(mix.stds) * np.sqrt(2.0) * erfinv(v[1]),
                               rtol=2e-5, atol=1e-6)
    # one random-bits call of 2 · P · n numbers serves both (K + 1 times fewer than Gumbel-max)
    def bits(jaxpr):  # the shapes of the random_bits calls, nested jaxprs included
        for e in jaxpr.eqns:
            if e.primitive.name == "random_bits":
                yield e.outvars[0].aval.shape
            for sub in e.params.values():
                if hasattr(sub, "jaxpr"):
                    yield from bits(getattr(sub.jaxpr, "jaxpr", sub.jaxpr))

    traced = jax.make_jaxpr(lambda k: dist.sample_symmetric(k, mix, 4))(jax.random.key(7))
    assert list(bits(traced.jaxpr)) == [(2, 4, 5)]
