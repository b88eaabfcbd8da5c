"""``pi_step="kl_matched"``: α_π = 2 α_σ / √(K − 1), the π step with the σ step's KL."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.mixture_pgpe import MixtureHyperparams, pi_step_size
from jpgpe.tasks.rastrigin import rastrigin


def _hp(lr_sigma=0.3, lr_pi=0.05):
    return MixtureHyperparams(0.1, lr_sigma, lr_pi, 0.9, float("nan"), -1.0)


def test_the_formula_and_its_edges():
    assert pi_step_size("kl_matched", _hp(), 10) == pytest.approx(0.2)
    assert pi_step_size("kl_matched", _hp(), 2) == pytest.approx(0.6)
    assert pi_step_size("kl_matched", _hp(), 1) == 0.05  # no π to move
    assert pi_step_size("fixed", _hp(), 10) == 0.05


@pytest.mark.parametrize("num_pairs", [1, 4])  # the fused and the dense update
def test_equals_the_fixed_rule_at_that_step_size(num_pairs):
    kw = dict(num_components=5, num_pairs=num_pairs, lr_mu=0.1, lr_sigma=0.3)
    rule = jpgpe.SysMPGPE(6, (-5.12, 5.12), pi_step="kl_matched", lr_pi=0.9, **kw)
    fixed = jpgpe.SysMPGPE(6, (-5.12, 5.12), lr_pi=2 * 0.3 / 2.0, **kw)
    step_r = jax.jit(jpgpe.loop.steps.ask_evaluate_tell(rule, rastrigin, sign=-1.0))
    step_f = jax.jit(jpgpe.loop.steps.ask_evaluate_tell(fixed, rastrigin, sign=-1.0))
    key = jax.random.key(3)
    s_r, s_f = rule.init(key), fixed.init(key)
    for i in range(20):
        s_r, s_f = step_r(s_r, jax.random.fold_in(key, i))[0], step_f(s_f, jax.random.fold_in(key, i))[0]
    for a, b in zip(s_r.mixture, s_f.mixture):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(s_r.mixture.weights, 0.2)  # π did move


def test_a_traced_sigma_rate_sets_the_pi_rate_per_run():
    s = jpgpe.SysMPGPE(3, (-1, 1), num_components=10, pi_step="kl_matched")
    hp = s.default_hyperparams()
    rates = jax.jit(jax.vmap(lambda lr: pi_step_size(
        "kl_matched", hp._replace(lr_sigma=lr), s.num_components)))(jnp.array([0.3, 0.6]))
    np.testing.assert_allclose(rates, [0.2, 0.4], rtol=1e-6)


def test_bad_rule_is_named():
    with pytest.raises(ValueError, match="pi_step must be one of"):
        jpgpe.SysMPGPE(3, (-1, 1), pi_step="natural")


def _kl_categorical(p, q):
    return np.sum(p * np.log(p / q), axis=0)


def _kl_gauss_sigma(s0, s1):  # KL(N(0, s0^2) || N(0, s1^2))
    return np.log(s1 / s0) + s0**2 / (2 * s1**2) - 0.5


def test_the_two_steps_have_equal_kl_on_average():
    """The derivation, checked by sampling: the paper's π step (add α_π f to the chosen π,
    renormalise) and σ step (Eq. 15) with the same factor f move the distribution by equal
    KL on average at the KL-matched α_π, for K = 3, 5 and 10."""
    rng = np.random.default_rng(0)
    n, f, lr_sigma = 200_000, 0.5, 0.01
    for k in (3, 5, 10):
        lr_pi = pi_step_size("kl_matched", _hp(lr_sigma=lr_sigma), k)
        pi = rng.dirichlet(np.full(k, 20.0), size=n).T  # (K, n), near uniform
        chosen = (rng.random(n) * pi.cumsum(0)[-1] >= pi.cumsum(0)).sum(0)
        stepped = pi + lr_pi * f * (np.arange(k)[:, None] == chosen)
        stepped /= stepped.sum(0)
        z = rng.standard_normal(n)
        sigma = 1.0 + lr_sigma * f * (z**2 - 1.0)
        ratio = _kl_categorical(pi, stepped).mean() / _kl_gauss_sigma(1.0, sigma).mean()
        assert ratio == pytest.approx(1.0, abs=0.08), k
