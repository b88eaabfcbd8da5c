"""The minimising remedies of issue 15, item 4: ``prune_below``, ``bounded_means`` and
``init_std="interval"`` (``docs/lab-notes/MINIMISE_MIXTURE.md``).

Each one: off by default and then without effect; does what it says on a small hand-made
state; bad values fail eagerly with a message naming what is allowed; the traced one works
per run under ``vmap``; the fused and dense paths agree with it on.
"""
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jpgpe
from jpgpe import kernels

from tests.test_kernels import both_paths


def test_prune_zeroes_small_weights_and_keeps_the_heaviest():
    w = jnp.asarray([[0.5, 0.04, 0.30], [0.45, 0.02, 0.30], [0.05, 0.94, 0.40]])
    pruned = np.asarray(kernels.prune(w, 0.1))
    np.testing.assert_array_equal(pruned, np.where([[1, 0, 1], [1, 0, 1], [0, 1, 1]], w, 0.0))
    # a column with every weight below the threshold keeps its heaviest one
    col = jnp.asarray([[0.2], [0.3]])
    np.testing.assert_array_equal(kernels.prune(col, 0.9), col.at[0].set(0.0))
    np.testing.assert_array_equal(kernels.prune(w, 0.0), w)  # 0: nothing changes


def test_floor_keeps_means_in_the_bounds_only_when_asked():
    params = {"weights": jnp.asarray([[0.5]]), "means": jnp.asarray([[-7.0, 0.3, 9.0]]),
              "stds": jnp.asarray([[1.0]])}
    np.testing.assert_array_equal(kernels.floor(params, 1e-8, 1e-6)["means"], params["means"])
    np.testing.assert_array_equal(kernels.floor(params, 1e-8, 1e-6, (-5.0, 5.0))["means"],
                                  jnp.asarray([[-5.0, 0.3, 5.0]]))


def _tell_once(strategy, state, key):
    """One jitted ask and tell of −|x|² from ``state``."""
    def once(state):
        pop, ask = strategy.ask(key, state)
        return strategy.tell(state, ask, -jnp.sum(pop**2, axis=1))
    return jax.jit(once)(state)


def _one_update(strategy, key=jax.random.key(1), hyperparams=None):
    state = strategy.init(jax.random.key(0), hyperparams)
    return state, _tell_once(strategy, state, key)


@pytest.mark.parametrize("num_pairs", [1, 3])  # the fused and the dense path
def test_pruned_components_lose_their_mass_and_are_never_drawn(num_pairs):
    s = jpgpe.SysMPGPE(4, (-2.0, 2.0), num_components=3, num_pairs=num_pairs, prune_below=0.2,
                       lr_pi=1e-4)  # π barely moves: the threshold decides
    state = s.init(jax.random.key(0))
    w = jnp.asarray([[0.15, 0.5, 0.3, 0.6], [0.25, 0.25, 0.3, 0.3], [0.6, 0.25, 0.4, 0.1]])
    state = state._replace(mixture=state.mixture._replace(weights=w), num_updates=jnp.asarray(5))
    new = _tell_once(s, state, jax.random.key(2))
    weights = np.asarray(new.mixture.weights)
    np.testing.assert_allclose(weights.sum(0), 1.0, rtol=1e-6)
    assert (weights[0, 0] == 0.0) and (weights[2, 3] == 0.0)  # 0.15 and 0.1 < 0.2: pruned
    assert np.all(weights[1:, 0] > 0) and np.all(weights[:2, 3] > 0)
    _, ask = jax.jit(jax.vmap(lambda k: s.ask(k, new)))(jax.random.split(jax.random.key(3), 500))
    assert not np.any((np.asarray(ask.components) == 0)[..., 0])  # never drawn again


def test_bounded_means_clip_a_step_that_leaves_the_interval():
    kwargs = dict(num_components=2, lr_mu=50.0, init_std=1.0)
    free = jpgpe.SysMPGPE(3, (-1.0, 1.0), **kwargs)
    bounded = jpgpe.SysMPGPE(3, (-1.0, 1.0), bounded_means=True, **kwargs)
    _, a = _one_update(free)
    _, b = _one_update(bounded)
    assert np.abs(np.asarray(a.mixture.means)).max() > 1.0  # the big step leaves the box...
    np.testing.assert_array_equal(np.asarray(b.mixture.means),
                                  np.clip(np.asarray(a.mixture.means), -1.0, 1.0))  # ...clipped
    assert "bounded_means=True" in repr(bounded) and "bounded_means" not in repr(free)


def test_interval_init_std_is_the_uniform_distributions():
    s = jpgpe.SysMPGPE(2, (-5.12, 5.12), init_std="interval")
    np.testing.assert_allclose(s.init(jax.random.key(0)).mixture.stds, 10.24 / math.sqrt(12))
    np.testing.assert_allclose(jpgpe.PGPE(2, (-5.12, 5.12), init_std="interval").init(
        jax.random.key(0)).mixture.stds, jpgpe.PGPE(2, (-5.12, 5.12)).init(
        jax.random.key(0)).mixture.stds, rtol=1e-6)  # PGPE's own default σ


def test_off_by_default_and_then_the_same_states():
    base = jpgpe.SysMPGPE(5, (-2.0, 2.0))
    off = jpgpe.SysMPGPE(5, (-2.0, 2.0), prune_below=None, bounded_means=False, init_std=None)
    zero = jpgpe.SysMPGPE(5, (-2.0, 2.0), prune_below=0.0)  # the step compiled in, pruning nothing
    assert base.default_hyperparams().prune_below == 0.0 and not base.bounded_means
    assert not base.prunes and zero.prunes and zero.default_hyperparams().prune_below == 0.0
    assert base.init_std is None and repr(base) == repr(off) != repr(zero)
    for other in (off, zero):
        for x, y in zip(jax.tree.leaves(_one_update(base)[1]),
                        jax.tree.leaves(_one_update(other)[1])):
            np.testing.assert_array_equal(x, y)


def test_a_strategy_built_without_pruning_refuses_a_threshold():
    s = jpgpe.SysMPGPE(3, (-1.0, 1.0), num_components=2)
    hp = s.default_hyperparams()._replace(prune_below=np.asarray([0.0, 0.1]))
    with pytest.raises(ValueError, match=r"^prune_below > 0 \(got array\(\[0. , 0.1\]\)\) needs "
                                         r"a strategy that prunes: build it with prune_below="):
        jpgpe.optimize(s, lambda x: -jnp.sum(x ** 2, -1), jax.random.key(0), num_evaluations=8,
                       num_runs=2, hyperparams=hp, progress=False)
    jpgpe.SysMPGPE(3, (-1.0, 1.0), num_components=2, prune_below=0.0).check_hyperparams(hp)


def test_prune_below_is_traced_per_run():
    s = jpgpe.SysMPGPE(6, (-2.0, 2.0), num_components=4, prune_below=0.0)
    start = s.init(jax.random.key(0))._replace(num_updates=jnp.asarray(3))
    start = start._replace(mixture=start.mixture._replace(
        weights=jnp.asarray([[0.1], [0.2], [0.3], [0.4]]) * jnp.ones((1, 6))))
    runs = jax.vmap(lambda t: start._replace(hyperparams=start.hyperparams._replace(prune_below=t)))(
        jnp.asarray([0.0, 0.15]))
    new = jax.jit(jax.vmap(lambda st: _tell_once(s, st, jax.random.key(1))))(runs)
    w = np.asarray(new.mixture.weights)
    assert np.all(w[0] > 0) and np.all(w[1, 0] == 0) and np.all(w[1, 1:] > 0)  # run 2 pruned
    np.testing.assert_array_equal(w[0], _tell_once(s, start, jax.random.key(1)).mixture.weights)


@pytest.mark.parametrize("k, p", [(1, 3), (4, 1)])
def test_fused_and_dense_agree_with_the_remedies_on(k, p):
    def make(optimizer=None):
        return jpgpe.MixturePGPE(5, (-2.0, 2.0), num_components=k, num_pairs=p, lr_mu=0.3,
                                 lr_sigma=0.2, lr_pi=0.2, prune_below=0.2, bounded_means=True,
                                 init_std="interval", optimizer=optimizer)
    fused, dense = make(), make(optax.sgd(1.0))
    assert fused.fused and not dense.fused
    final, (gap, _) = jax.jit(lambda key: both_paths(dense, fused, key, 120))(jax.random.key(4))
    assert float(np.max(np.asarray(gap))) < 1e-5
    assert np.abs(np.asarray(final.mixture.means)).max() <= 2.0
    if k > 1:
        assert np.any(np.asarray(final.mixture.weights) == 0.0)  # something was pruned


def test_bad_values_fail_eagerly():
    with pytest.raises(ValueError, match=r"^prune_below must lie in \[0, 1\), got 1.0$"):
        jpgpe.SysMPGPE(2, prune_below=1.0)
    with pytest.raises(ValueError, match=r"^prune_below must lie in \[0, 1\), got -0.1$"):
        jpgpe.SysMPGPE(2, prune_below=-0.1)
    hp = jpgpe.SysMPGPE(2).default_hyperparams()._replace(prune_below=np.asarray([0.1, 2.0]))
    with pytest.raises(ValueError, match=r"^prune_below must lie in \[0, 1\)"):
        jpgpe.SysMPGPE(2).init(jax.random.key(0), hp)
    with pytest.raises(ValueError, match=r"^init_std must be None, a number > 0 or 'interval', "
                                         r"got 'wide'$"):
        jpgpe.SysMPGPE(2, init_std="wide")
