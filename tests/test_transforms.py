"""Post-step transforms (:mod:`jpgpe.transforms`): ``prune``, ``bound_means`` and ``chain``,
and the interval initial σ they were studied with (``docs/research/minimise_mixture.md``).

Each transform on a small hand-made mixture; ``chain`` applies them after every ``tell`` on
the fused path (SyS-MPGPE with one pair), the dense path (several pairs) and MPGPE's
baseline samples, not after a batch without a finite reward; a chained strategy is a
strategy: hashable, fingerprinted, run by ``optimize`` over vmapped runs and resumed from a
checkpoint.
"""
import functools
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from dense import dense as dense_twin
from jpgpe import transforms
from jpgpe.distributions import Mixture
from jpgpe.loop import driver
from jpgpe.loop.programs import programs

from tests.test_updates import both_paths
from tests.test_loop_accounting import Stop, crash_after_first_checkpoint

#: the update paths a chain must follow: fused (one pair), dense (three pairs), baseline
PATHS = {
    "fused": lambda **kw: jpgpe.SysMPGPE(4, (-2.0, 2.0), num_components=3, num_pairs=1, **kw),
    "dense": lambda **kw: jpgpe.SysMPGPE(4, (-2.0, 2.0), num_components=3, num_pairs=3, **kw),
    "MPGPE": lambda **kw: jpgpe.MPGPE(4, (-2.0, 2.0), num_components=3, num_samples=3, **kw),
}
#: weights (K = 3, n = 4) with small entries for a 0.2 threshold to prune
SMALL = jnp.asarray([[0.15, 0.5, 0.3, 0.6], [0.25, 0.25, 0.3, 0.3], [0.6, 0.25, 0.4, 0.1]])


def sphere(pop):
    return -jnp.sum(pop**2, axis=-1)


def mixture(weights, means=None):
    weights = jnp.asarray(weights)
    means = jnp.zeros_like(weights) if means is None else jnp.asarray(means)
    return Mixture(weights=weights, means=means, stds=jnp.ones_like(weights))


def with_weights(strategy, weights, num_updates=5):
    state = strategy.init(jax.random.key(0))
    return state._replace(mixture=state.mixture._replace(weights=jnp.asarray(weights)),
                          num_updates=jnp.asarray(num_updates))


@functools.lru_cache(maxsize=None)
def _teller(strategy):
    """``(state, key) -> (ask_state, new state)``: one jitted ask and tell of −|x|²."""
    def once(state, key):
        pop, ask = strategy.ask(key, state)
        return ask, strategy.tell(state, ask, sphere(pop))
    return jax.jit(once)


def _tell_once(strategy, state, key):
    return _teller(strategy)(state, key)


# ------------------------------------------------------------------ the transforms alone

def test_prune_zeroes_small_weights_keeps_the_heaviest_and_renormalises():
    w = [[0.5, 0.04, 0.25], [0.45, 0.02, 0.25], [0.05, 0.94, 0.5]]
    got = np.asarray(transforms.prune(0.1).apply(mixture(w), None).weights)
    # column 0 loses 0.05 and is renormalised; column 1 keeps only 0.94; column 2 is kept
    np.testing.assert_allclose(got, [[0.5 / 0.95, 0.0, 0.25], [0.45 / 0.95, 0.0, 0.25],
                                     [0.0, 1.0, 0.5]], rtol=1e-6)
    assert got[2, 0] == got[0, 1] == got[1, 1] == 0.0
    # a column with every weight below the threshold keeps its heaviest one
    np.testing.assert_array_equal(
        transforms.prune(0.9).apply(mixture([[0.25], [0.75]]), None).weights, [[0.0], [1.0]])
    # a weight equal to the threshold stays (dyadic weights: the renormalisation is exact)
    at = jnp.asarray([[0.25], [0.5], [0.25]])
    np.testing.assert_array_equal(transforms.prune(0.25).apply(mixture(at), None).weights, at)
    # 0 prunes nothing
    dyadic = jnp.asarray([[0.5, 0.125], [0.25, 0.375], [0.25, 0.5]])
    np.testing.assert_array_equal(transforms.prune(0.0).apply(mixture(dyadic), None).weights,
                                  dyadic)
    # means and σ are untouched
    m = mixture(w, means=np.arange(9.0).reshape(3, 3))
    pruned = transforms.prune(0.1).apply(m, None)
    np.testing.assert_array_equal(pruned.means, m.means)
    np.testing.assert_array_equal(pruned.stds, m.stds)


def test_bound_means_clips_to_the_init_interval_or_to_given_bounds():
    s = jpgpe.SysMPGPE(3, (-1.0, 2.0), num_components=1)
    m = mixture([[1.0, 1.0, 1.0]], means=[[-7.0, 0.25, 9.0]])
    clip = lambda t: np.asarray(t.apply(m, s).means)  # noqa: E731
    np.testing.assert_array_equal(clip(transforms.bound_means()), [[-1.0, 0.25, 2.0]])
    np.testing.assert_array_equal(clip(transforms.bound_means(-5.0, 5.0)), [[-5.0, 0.25, 5.0]])
    np.testing.assert_array_equal(clip(transforms.bound_means(low=0.5)), [[0.5, 0.5, 2.0]])
    np.testing.assert_array_equal(clip(transforms.bound_means(high=0.0)), [[-1.0, 0.0, 0.0]])
    out = transforms.bound_means().apply(m, s)
    np.testing.assert_array_equal(out.weights, m.weights)
    np.testing.assert_array_equal(out.stds, m.stds)


def test_bad_transforms_fail_eagerly():
    for bad in (1.0, -0.1, math.nan):
        with pytest.raises(ValueError, match=r"^threshold must lie in \[0, 1\), got"):
            transforms.prune(bad)
    with pytest.raises(ValueError, match=r"^bounds must satisfy low < high"):
        transforms.bound_means(1.0, -1.0)
    with pytest.raises(TypeError, match=r"^a transform needs an apply\(mixture, strategy\) "
                                        r"method, got"):
        transforms.chain(jpgpe.SysMPGPE(3), object())
    with pytest.raises(TypeError, match=r"^transforms apply to a PGPE-family strategy \(PGPE, "
                                        r"SysMPGPE, MPGPE\), got ES$"):
        transforms.chain(jpgpe.ES(3), transforms.prune(0.1))


# ------------------------------------------------------------------ chain

@pytest.mark.parametrize("path", sorted(PATHS))
def test_chain_applies_the_transforms_after_every_tell(path):
    """At each of several updates the chained ``tell`` equals the inner ``tell`` followed by
    the transforms in order, by hand: clip the means, then prune and renormalise π."""
    inner = PATHS[path](lr_mu=8.0, lr_pi=0.05)  # big μ steps leave the box
    s = transforms.chain(inner, transforms.bound_means(), transforms.prune(0.2))
    assert (s.fused if path != "MPGPE" else False) is (path == "fused")
    state = with_weights(s, SMALL)
    ask_fn, tell, inner_tell = jax.jit(s.ask), jax.jit(s.tell), jax.jit(inner.tell)
    clipped = pruned = 0
    for t in range(6):
        pop, ask = ask_fn(jax.random.key(t), state)
        rewards = sphere(pop)
        plain, new = inner_tell(state, ask, rewards), tell(state, ask, rewards)
        means = np.clip(np.asarray(plain.mixture.means), -2.0, 2.0)
        w = np.asarray(plain.mixture.weights)
        w = np.where((w >= 0.2) | (w == w.max(0)), w, 0.0)
        np.testing.assert_allclose(new.mixture.means, means, rtol=1e-6, err_msg=str(t))
        np.testing.assert_allclose(new.mixture.weights, w / w.sum(0), rtol=1e-6, err_msg=str(t))
        np.testing.assert_array_equal(new.mixture.stds, plain.mixture.stds)
        for a, b in ((new.baseline, plain.baseline), (new.best_reward, plain.best_reward),
                     (new.num_updates, plain.num_updates)):
            np.testing.assert_array_equal(a, b)
        clipped += int(np.any(np.abs(np.asarray(plain.mixture.means)) > 2.0))
        pruned += int(np.any(w == 0.0))
        state = new
    assert clipped and pruned == 6  # both transforms had something to do


@pytest.mark.parametrize("path", sorted(PATHS))
def test_pruned_components_are_never_drawn_again(path):
    s = transforms.chain(PATHS[path](lr_pi=1e-4), transforms.prune(0.2))  # π barely moves
    state = with_weights(s, SMALL)
    ask, state = _tell_once(s, state, jax.random.key(2))
    weights = np.asarray(state.mixture.weights)
    np.testing.assert_allclose(weights.sum(0), 1.0, rtol=1e-6)
    assert weights[0, 0] == 0.0 and weights[2, 3] == 0.0  # 0.15 and 0.1 < 0.2: pruned
    assert np.all(weights[1:, 0] > 0) and np.all(weights[:2, 3] > 0)
    for t in range(3, 8):  # more updates: the next step's floor never brings them back
        ask, state = _tell_once(s, state, jax.random.key(t))
        w = np.asarray(state.mixture.weights)
        assert w[0, 0] == 0.0 and w[2, 3] == 0.0, t
        if path != "MPGPE":
            comps = np.asarray(ask.components)
            assert not np.any(comps[:, 0] == 0) and not np.any(comps[:, 3] == 2), t
    draws = jax.jit(lambda m: jpgpe.distributions.sample(jax.random.key(9), m, 1000)[1])(
        state.mixture)
    assert not np.any(np.asarray(draws)[..., 0] == 0) and not np.any(np.asarray(draws)[..., 3] == 2)


@pytest.mark.parametrize("path", sorted(PATHS))
def test_a_batch_without_a_finite_reward_leaves_the_state_unchanged(path):
    """No update, and no transform either: the unpruned small weights and the means outside
    the bounds stay as they were."""
    s = transforms.chain(PATHS[path](), transforms.prune(0.2), transforms.bound_means(-0.5, 0.5))
    state = with_weights(s, SMALL)
    state = state._replace(mixture=state.mixture._replace(means=state.mixture.means * 10))
    _, ask = s.ask(jax.random.key(1), state)
    for bad in (jnp.nan, jnp.inf, -jnp.inf):
        new = jax.jit(s.tell)(state, ask, jnp.full(s.population_size, bad))
        for a, b in zip(jax.tree.leaves(new), jax.tree.leaves(state)):
            np.testing.assert_array_equal(a, b)
    # one finite reward is enough for an update and the transforms
    rewards = jnp.full(s.population_size, jnp.nan).at[0].set(-1.0)
    new = jax.jit(s.tell)(state, ask, rewards)
    assert np.abs(np.asarray(new.mixture.means)).max() <= 0.5
    assert int(new.num_updates) == 6


def test_chain_of_a_chain_flattens_and_is_a_hashable_configuration():
    inner = jpgpe.SysMPGPE(3, num_components=4)
    a, b = transforms.prune(0.1), transforms.bound_means()
    flat = transforms.chain(inner, a, b)
    nested = transforms.chain(transforms.chain(inner, a), b)
    assert nested == flat and hash(nested) == hash(flat)
    assert nested.inner is inner and nested.transforms == (a, b)
    assert transforms.chain(inner, b, a) != flat  # the order is part of the configuration
    assert transforms.chain(inner, transforms.prune(0.2), b) != flat
    assert repr(flat) == ("Transformed(inner=SysMPGPE(num_params=3, num_components=4), "
                          "transforms=(Prune(threshold=0.1), BoundMeans(low=None, high=None)))")
    assert flat.fingerprint() == {
        "strategy": "Transformed", "inner": inner.fingerprint(),
        "transforms": [{"type": "Prune", "threshold": 0.1},
                       {"type": "BoundMeans", "low": None, "high": None}]}
    # the inner strategy's protocol and configuration
    assert (flat.num_params, flat.init_interval, flat.population_size) == (3, (-1.0, 1.0), 2)
    assert flat.num_components == 4 and flat.default_hyperparams() == inner.default_hyperparams()
    assert flat.sample_axes() == inner.sample_axes()
    same = transforms.chain(jpgpe.SysMPGPE(3, num_components=4), transforms.prune(0.1),
                            transforms.bound_means())
    assert programs(same, sphere, 1.0, None, 2, 1) is programs(flat, sphere, 1.0, None, 2, 1)


def test_transforms_apply_in_the_order_given():
    """Two disjoint bounds: the last one given wins, also through a nested chain."""
    inner = jpgpe.SysMPGPE(3, (-3.0, 3.0), num_components=2)
    low, high = transforms.bound_means(-2.0, -1.0), transforms.bound_means(1.0, 2.0)
    state = inner.init(jax.random.key(0))
    for s, want in ((transforms.chain(inner, low, high), 1.0),
                    (transforms.chain(inner, high, low), -1.0),
                    (transforms.chain(transforms.chain(inner, high), low), -1.0)):
        _, new = _tell_once(s, state, jax.random.key(1))
        np.testing.assert_array_equal(new.mixture.means, want)


def test_no_transform_gives_the_inner_strategys_states():
    s = jpgpe.SysMPGPE(5, (-2.0, 2.0))
    state = s.init(jax.random.key(0))
    for other in (transforms.chain(s), transforms.chain(s, transforms.prune(0.0))):
        _, a = _tell_once(s, state, jax.random.key(1))
        _, b = _tell_once(other, state, jax.random.key(1))
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
            np.testing.assert_allclose(x, y, rtol=1e-6)


@pytest.mark.parametrize("k, p", [(1, 3), (4, 1)])
def test_fused_and_dense_agree_with_the_transforms_on(k, p):
    def make(twin=lambda s: s):
        inner = twin(jpgpe.SysMPGPE(5, (-2.0, 2.0), num_components=k, num_pairs=p, lr_mu=0.3,
                                    lr_sigma=0.2, lr_pi=0.2, init_std="interval"))
        return transforms.chain(inner, transforms.prune(0.2), transforms.bound_means())
    fused, dense = make(), make(dense_twin)
    assert fused.fused and not dense.fused
    final, (gap, _) = jax.jit(lambda key: both_paths(dense, fused, key, 120))(jax.random.key(4))
    assert float(np.max(np.asarray(gap))) < 1e-5
    assert np.abs(np.asarray(final.mixture.means)).max() <= 2.0
    if k > 1:
        assert np.any(np.asarray(final.mixture.weights) == 0.0)  # something was pruned


def test_interval_init_std_is_the_uniform_distributions():
    s = jpgpe.SysMPGPE(2, (-5.12, 5.12), init_std="interval")
    np.testing.assert_allclose(s.init(jax.random.key(0)).mixture.stds, 10.24 / math.sqrt(12))
    np.testing.assert_allclose(jpgpe.PGPE(2, (-5.12, 5.12), init_std="interval").init(
        jax.random.key(0)).mixture.stds, jpgpe.PGPE(2, (-5.12, 5.12)).init(
        jax.random.key(0)).mixture.stds, rtol=1e-6)  # PGPE's own default σ


# ------------------------------------------------------------------ in optimize

def chained(num_pairs=2):
    return transforms.chain(jpgpe.SysMPGPE(3, (-1.0, 1.0), num_components=4, num_pairs=num_pairs,
                                           lr_mu=0.5, init_std="interval"),
                            transforms.bound_means(), transforms.prune(0.15))


def test_a_chained_strategy_runs_in_optimize_over_vmapped_runs():
    s = chained()
    hp = s.default_hyperparams()._replace(lr_mu=jnp.asarray([0.1, 0.5, 1.0]))
    res = jpgpe.optimize(s, lambda x: -jnp.sum((x - 0.9) ** 2, -1), jax.random.key(0),
                         num_evaluations=4 * 40, num_runs=3, hyperparams=hp, num_log_points=4,
                         progress=False)
    means = np.asarray(res.final_state.mixture.means)
    weights = np.asarray(res.final_state.mixture.weights)
    assert means.shape == (3, 4, 3) and np.abs(means).max() <= 1.0
    np.testing.assert_allclose(weights.sum(1), 1.0, rtol=1e-5)
    assert np.any(weights == 0.0)
    assert res.best_params.shape == (3, 3) and np.all(np.isfinite(res.best_so_far))
    # run r alone is run r of the batch
    alone = jpgpe.optimize(s, lambda x: -jnp.sum((x - 0.9) ** 2, -1), jax.random.key(0),
                           num_evaluations=4 * 40, num_runs=3, num_log_points=4, progress=False,
                           hyperparams=s.default_hyperparams()._replace(lr_mu=0.5))
    np.testing.assert_allclose(alone.final_state.mixture.means[1], means[1], rtol=1e-6)


def test_a_chained_run_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    s = chained()
    path = os.path.join(tmp_path, "c.npz")
    kw = dict(num_evaluations=4 * 24, num_runs=2, num_log_points=4, progress=False,
              checkpoint_path=path, checkpoint_every=2)
    full = jpgpe.optimize(s, sphere, jax.random.key(2), **{**kw, "checkpoint_path": None})

    real = crash_after_first_checkpoint(monkeypatch, path)
    with pytest.raises(Stop):
        jpgpe.optimize(s, sphere, jax.random.key(2), **kw)
    monkeypatch.setattr(driver, "run_segments", real)
    resumed = jpgpe.optimize(chained(), sphere, jax.random.key(2), resume=True, **kw)
    for a, b in zip(jax.tree.leaves(resumed.final_state), jax.tree.leaves(full.final_state)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(resumed.best_so_far, full.best_so_far)
    # the transforms are part of the checkpoint's fingerprint
    with pytest.raises(jpgpe.CheckpointError, match="transforms"):
        jpgpe.optimize(transforms.chain(s.inner, transforms.prune(0.3)), sphere,
                       jax.random.key(2), resume=True, **kw)


def test_a_chained_strategy_starts_where_it_is_told():
    """``init(key, mean=m)`` of a chained strategy is the inner strategy's: the mixture
    shifted so that its mean is m."""
    s = jpgpe.SysMPGPE(4, (-2.0, 2.0), num_components=3)
    wrapped = jpgpe.transforms.chain(s, jpgpe.transforms.prune(0.01))
    m = jnp.array([1.5, -1.0, 0.25, 0.0])
    got = wrapped.init(jax.random.key(0), mean=m)
    want = s.init(jax.random.key(0), mean=m)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want)):
        np.testing.assert_array_equal(a, b)
    assert not np.allclose(got.mixture.means, s.init(jax.random.key(0)).mixture.means)
