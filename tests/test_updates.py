"""The two ways of applying a PGPE-family update (jpgpe.updates) give the same mixture.

The fused kernel runs when one component per parameter moves; the dense twin of
``tests/dense.py`` takes the same step through the dense path. Over every configuration of
switches the fused kernel serves, both must give the same new state from the same state
and rewards, at every update of a long run that includes batches with NaN rewards and
batches where no reward is finite. (Whole trajectories are not compared: they are chaotic,
so rounding-level differences grow.) The static switch (σ on positive factors only) makes a
program of its own; the known maximum and the factor floor are hyperparameters, so their
four combinations run as four runs of one vmapped program.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from dense import dense
from jpgpe import updates

N = 5

# (num_components, num_pairs) pairs the fused kernel serves
FUSED_SIZES = [(1, 1), (1, 3), (4, 1)]
# (max_reward, min_factor), one run each: None is the default (no known maximum, the
# default floor)
SWITCHES = [(None, None), (0.0, None), (None, -1.0), (0.0, -1.0)]


def flaky_sphere(x):
    """−|x − 0.7|²; a batch is all NaN with probability 1/7, one member NaN with 1/7."""
    u = jax.random.uniform(jax.random.key(jnp.sum(jnp.abs(x) * 1e4).astype(jnp.int32)))
    values = -jnp.sum((x - 0.7) ** 2, axis=-1)
    values = jnp.where(u < 1 / 7, jnp.nan, values)
    return values.at[0].set(jnp.where((u > 0.5) & (u < 0.5 + 1 / 7), jnp.nan, values[0]))


def both_paths(dense, fused, key, num_updates, hyperparams=None):
    """Follow the dense path's trajectory; at every update also tell the fused kernel the
    same state, population and rewards. Returns the final dense state and, per update, the
    largest difference between the two new mixtures (relative to 1 + |value|)."""
    state = dense.init(jax.random.fold_in(key, 0), hyperparams)

    def step(state, k):
        pop, ask = dense.ask(k, state)
        rewards = flaky_sphere(pop)
        a, b = dense.tell(state, ask, rewards), fused.tell(state, ask, rewards)
        gap = jnp.max(jnp.stack([
            jnp.max(jnp.where(x == y, 0.0, jnp.abs(x - y) / (1 + jnp.abs(x))))
            for x, y in zip(jax.tree.leaves((a.mixture, a.baseline, a.best_reward)),
                            jax.tree.leaves((b.mixture, b.baseline, b.best_reward)))]))
        same_count = (a.num_updates == b.num_updates)
        return a, (gap, same_count)

    return jax.lax.scan(step, state, jax.random.split(key, num_updates))


def make(k, p, sigma_positive_only, max_reward=None, min_factor=None):
    return jpgpe.SysMPGPE(N, (-2.0, 2.0), num_components=k, num_pairs=p,
                          sigma_positive_only=sigma_positive_only, max_reward=max_reward,
                          min_factor=min_factor, lr_mu=0.3, lr_sigma=0.2, lr_pi=0.2)


def switched(strategy):
    """Its hyperparameters with SWITCHES as a leading axis, one combination per run."""
    hps = [make(strategy.num_components, strategy.num_pairs, strategy.sigma_positive_only,
                *switch).default_hyperparams() for switch in SWITCHES]
    return jax.tree.map(lambda *v: jnp.stack([jnp.asarray(x, jnp.float32) for x in v]), *hps)


@pytest.mark.parametrize("k, p", FUSED_SIZES)
@pytest.mark.parametrize("sigma_positive_only", [True, False])
def test_fused_kernel_equals_dense_path(k, p, sigma_positive_only):
    fused = make(k, p, sigma_positive_only)
    slow = dense(make(k, p, sigma_positive_only))
    assert fused.fused and not slow.fused
    key, hps = jax.random.key(4), switched(fused)
    run = jax.vmap(lambda hp: both_paths(slow, fused, key, 120, hp))
    final, (gap, same_count) = jax.jit(run)(hps)
    assert np.all(np.asarray(same_count))
    assert float(np.max(np.asarray(gap))) < 1e-5, np.asarray(gap)
    start = fused.init(jax.random.fold_in(key, 0)).mixture.means
    for means in np.asarray(final.mixture.means):  # each run's updates moved its mixture
        assert (means != np.asarray(start)).any()


def test_fused_is_chosen_by_what_the_update_needs():
    assert jpgpe.SysMPGPE(3, num_pairs=1).fused
    assert jpgpe.PGPE(3, num_pairs=8).fused
    assert not jpgpe.SysMPGPE(3, num_pairs=2).fused  # two pairs may move two components
    assert not hasattr(jpgpe.MPGPE(3), "fused")  # baseline samples move every component
    assert updates.use_fused(1, 5) and updates.use_fused(3, 1)
    assert not updates.use_fused(2, 2)


def test_fused_update_writes_only_the_moving_entries():
    mix = jpgpe.Mixture(*(jnp.asarray(v) for v in (
        np.full((3, 2), 1 / 3), np.arange(6.0).reshape(3, 2), np.ones((3, 2)))))
    mask = jnp.asarray([[True, False], [False, False], [False, True]])
    entries = {"weights": jnp.full((1, 2), 1 / 3), "means": jnp.asarray([[0.0, 5.0]]),
               "stds": jnp.ones((1, 2))}
    grads = {"weights": jnp.ones((1, 2)), "means": jnp.ones((1, 2)), "stds": -jnp.ones((1, 2))}
    lr = {"weights": 0.5, "means": 2.0, "stds": 10.0}
    new = updates.fused_update(mix, entries, grads, mask, lr, jnp.asarray(True))
    np.testing.assert_allclose(new.means, [[2.0, 1.0], [2.0, 3.0], [4.0, 7.0]])
    floored = updates.MIN_STD
    np.testing.assert_allclose(new.stds, [[floored, 1.0], [1.0, 1.0], [1.0, floored]])
    w = np.asarray(new.weights)
    np.testing.assert_allclose(w.sum(0), 1.0, rtol=1e-6)
    np.testing.assert_allclose(w[0, 0] / w[1, 0], (1 / 3 + 0.5) / (1 / 3), rtol=1e-6)
    same = updates.fused_update(mix, entries, grads, mask, lr, jnp.asarray(False))
    for x, y in zip(same, mix):
        np.testing.assert_array_equal(x, y)
