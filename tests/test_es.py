"""The (μ,λ)-ES: comma selection, the log-normal self-adaptation, recombination, the step
bounds, and that it does better than random search at the same budget."""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.strategies.es import ESAsk


def test_parents_are_the_best_mu_offspring_best_first():
    s = jpgpe.ES(3, (-1.0, 1.0), num_parents=4, num_offspring=11)
    state = s.init(jax.random.key(0))
    offspring, ask = s.ask(jax.random.key(1), state)
    rewards = np.random.default_rng(2).permutation(11).astype(np.float32) - 3.0
    new = jax.jit(s.tell)(state, ask, jnp.asarray(rewards))
    order = sorted(range(11), key=lambda i: -rewards[i])[:4]  # the 4 best, best first
    np.testing.assert_array_equal(np.asarray(new.parents), np.asarray(offspring)[order])
    np.testing.assert_array_equal(np.asarray(new.steps), np.asarray(ask.steps)[order])
    np.testing.assert_array_equal(np.asarray(new.parent_rewards), rewards[order])
    np.testing.assert_array_equal(np.asarray(s.center(new)), np.asarray(offspring)[order[0]])
    assert int(new.num_updates) == 1


def test_selection_ranks_a_nonfinite_reward_last():
    s = jpgpe.ES(2, (-1.0, 1.0), num_parents=2, num_offspring=4)
    state = s.init(jax.random.key(0))
    offspring = jnp.arange(8.0).reshape(4, 2)
    ask = ESAsk(offspring, jnp.ones((4, 2)))
    new = s.tell(state, ask, jnp.array([jnp.nan, 1.0, 5.0, -2.0]))
    np.testing.assert_array_equal(np.asarray(new.parents), [[4.0, 5.0], [2.0, 3.0]])
    np.testing.assert_array_equal(np.asarray(new.parent_rewards), [5.0, 1.0])


def test_without_self_adaptation_each_offspring_mutates_one_parent():
    """τ' = τ = 0: an offspring keeps its parent's steps, and moves by steps · N(0, 1)."""
    s = jpgpe.ES(2, (-1.0, 1.0), num_parents=3, num_offspring=4000, tau_global=0.0,
                 tau_local=0.0)
    state = s.init(jax.random.key(0))
    state = state._replace(steps=jnp.array([[0.1, 0.2], [1.0, 2.0], [3.0, 0.5]]))
    offspring, ask = jax.jit(s.ask)(jax.random.key(1), state)
    steps, parents = np.asarray(ask.steps), np.asarray(state.parents)
    which = [int(np.flatnonzero((np.asarray(state.steps) == row).all(1))[0]) for row in steps]
    counts = np.bincount(which, minlength=3)
    assert counts.min() > 4000 / 3 - 5 * math.sqrt(4000 * 2 / 9)  # parents chosen uniformly
    z = (np.asarray(offspring) - parents[which]) / steps
    assert abs(z.mean()) < 0.05 and abs(z.std() - 1.0) < 0.03


def test_log_normal_self_adaptation_has_schwefels_moments():
    """log(s'/s) = τ' N(0, 1) + τ N_i(0, 1): variance τ'² + τ² per parameter, covariance τ'²
    between the parameters of one offspring (the shared factor)."""
    n = 4
    s = jpgpe.ES(n, (-1.0, 1.0), num_parents=1, num_offspring=40_000, init_step=0.3)
    tau_g, tau_l = 1 / math.sqrt(2 * n), 1 / math.sqrt(2 * math.sqrt(n))
    hp = s.default_hyperparams()
    assert (hp.tau_global, hp.tau_local) == pytest.approx((tau_g, tau_l))
    state = s.init(jax.random.key(0))
    offspring, ask = jax.jit(s.ask)(jax.random.key(3), state)
    logs = np.log(np.asarray(ask.steps, np.float64) / 0.3)
    cov = np.cov(logs.T)
    assert abs(logs.mean()) < 0.01
    np.testing.assert_allclose(np.diag(cov), tau_g**2 + tau_l**2, rtol=0.04)
    off = cov[~np.eye(n, dtype=bool)]
    np.testing.assert_allclose(off, tau_g**2, rtol=0.15)
    z = (np.asarray(offspring) - np.asarray(state.parents)[0]) / np.asarray(ask.steps)
    assert abs(z.mean()) < 0.02 and abs(z.std() - 1.0) < 0.02


def test_intermediate_recombination_starts_from_the_parents_mean():
    s = jpgpe.ES(2, (-1.0, 1.0), num_parents=2, num_offspring=3000, recombination="intermediate",
                 tau_global=0.0, tau_local=0.0)
    state = s.init(jax.random.key(0))._replace(
        parents=jnp.array([[0.0, 10.0], [2.0, 20.0]]), steps=jnp.array([[1.0, 0.5], [4.0, 0.02]]))
    offspring, ask = jax.jit(s.ask)(jax.random.key(1), state)
    np.testing.assert_allclose(np.asarray(ask.steps), np.broadcast_to([2.0, 0.1], (3000, 2)), rtol=1e-5)
    z = (np.asarray(offspring) - [1.0, 15.0]) / [2.0, 0.1]
    assert np.all(np.abs(z.mean(0)) < 0.06) and np.all(np.abs(z.std(0) - 1.0) < 0.04)


def test_steps_stay_within_their_bounds():
    s = jpgpe.ES(3, (-1.0, 1.0), num_parents=2, num_offspring=500, min_step=0.01, max_step=0.5,
                 tau_global=3.0, tau_local=3.0)
    state = s.init(jax.random.key(0))._replace(steps=jnp.full((2, 3), 0.05))
    _, ask = jax.jit(s.ask)(jax.random.key(1), state)
    steps = np.asarray(ask.steps)
    assert steps.min() == pytest.approx(0.01) and steps.max() == pytest.approx(0.5)
    assert ((steps > 0.011) & (steps < 0.49)).any()  # not everything clipped
    hp = jpgpe.ES(3, (-2.0, 4.0)).default_hyperparams()
    assert hp.max_step == pytest.approx(60.0) and hp.init_step == pytest.approx(6 / math.sqrt(12))


def test_init_draws_parents_uniformly_in_the_interval():
    s = jpgpe.ES(5, (-2.0, 6.0), num_parents=400, num_offspring=401)
    state = s.init(jax.random.key(0))
    p = np.asarray(state.parents)
    assert p.min() >= -2.0 and p.max() <= 6.0
    assert abs(p.mean() - 2.0) < 0.1 and abs(p.std() - 8 / math.sqrt(12)) < 0.1
    np.testing.assert_allclose(np.asarray(state.steps), 8 / math.sqrt(12), rtol=1e-6)
    assert np.all(np.isneginf(np.asarray(state.parent_rewards)))


def test_es_beats_random_search_at_equal_budget_on_a_sphere():
    """A 10-D sphere, 3000 evaluations per run: the ES's worst run beats the best of four
    random searches of 3000 uniform samples by orders of magnitude (keeping the worst
    offspring instead wanders off). Intermediate recombination: (5,30) without it stalls
    in some runs at this budget."""
    n, budget, runs = 10, 3000, 4
    target = np.linspace(-2.0, 2.0, n)

    def sphere(x):
        return jnp.sum((x - target) ** 2, axis=-1)

    s = jpgpe.ES(n, (-5.0, 5.0), num_parents=5, num_offspring=30, recombination="intermediate")
    res = jpgpe.optimize(s, sphere, jax.random.key(0), num_evaluations=budget, num_runs=runs,
                         maximize=False, num_log_points=2, progress=False)
    rng = np.random.default_rng(0)
    random_best = min(((rng.uniform(-5.0, 5.0, (budget, n)) - target) ** 2).sum(1).min()
                      for _ in range(runs))
    assert random_best > 5.0  # what random search reaches at this budget
    assert res.best_reward.max() < random_best / 1000, (res.best_reward, random_best)
    # the centre (best parent of the last generation) is as good as the best sample seen
    assert np.all(np.asarray(sphere(res.center_params)) < random_best / 1000)


def test_the_state_follows_jaxs_default_float():
    """float32 offspring, steps and parents by default; float64 under x64."""
    for x64, dtype in ((False, jnp.float32), (True, jnp.float64)):
        with jax.enable_x64(x64):
            s = jpgpe.ES(3, (-1.0, 1.0), num_parents=2, num_offspring=5)
            state = s.init(jax.random.key(0))
            offspring, ask = s.ask(jax.random.key(1), state)
            new = s.tell(state, ask, jnp.arange(5.0, dtype=dtype))
            for leaf in (offspring, ask.steps, new.parents, new.steps, new.parent_rewards):
                assert leaf.dtype == dtype


def test_ask_follows_the_documented_mutation_formula():
    """σ' = clip(σ̄ exp(τ' N(0,1) + τ N_j(0,1))), x' = x̄ + σ' N_j(0,1), with the keys of
    ``split(key, 4)`` (recombination, τ', τ, x); the moment tests cannot see a sign flip of
    a symmetric draw, this exact formula does."""
    s = jpgpe.ES(3, (-1.0, 1.0), num_parents=2, num_offspring=5, recombination="intermediate",
                 tau_global=0.3, tau_local=0.2)
    state = s.init(jax.random.key(0))
    state = state._replace(steps=jnp.array([[0.5, 1.0, 2.0], [2.0, 1.0, 0.5]]))
    offspring, ask = jax.jit(s.ask)(jax.random.key(1), state)
    _, kg, kl, kx = jax.random.split(jax.random.key(1), 4)
    base_x = np.asarray(state.parents).mean(0)
    base_s = np.exp(np.log(np.asarray(state.steps)).mean(0))
    steps = base_s * np.exp(0.3 * np.asarray(jax.random.normal(kg, (5, 1)))
                            + 0.2 * np.asarray(jax.random.normal(kl, (5, 3))))
    np.testing.assert_allclose(np.asarray(ask.steps), steps, rtol=1e-5)
    np.testing.assert_allclose(np.asarray(offspring),
                               base_x + steps * np.asarray(jax.random.normal(kx, (5, 3))),
                               rtol=1e-5, atol=1e-6)
