"""``jpgpe.pytree``: strategies over pytrees of parameters, the inner flat strategy's
numbers exactly, and ``optimize`` of a fitness of pytree batches through ``unwrap``."""
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe.loop import fitness as fitness_kinds
from jpgpe.loop import programs
from jpgpe.pytrees import unwrap

# leaves in jax.tree_util order: b (2,), s (), w (3, 2) -> 9 parameters
# (NumPy constants: every eager jnp operation is one more compilation)
TEMPLATE = {"w": np.zeros((3, 2), np.float32), "b": np.zeros(2, np.float32),
            "s": np.zeros((), np.float32)}
TARGET = {"w": np.arange(6, dtype=np.float32).reshape(3, 2) / 5 - 0.5,
          "b": np.array([0.3, -0.2], np.float32), "s": np.array(0.1, np.float32)}


def _inner():
    return jpgpe.SysMPGPE(9, (-1, 1), num_components=3, num_pairs=3)


def _by_hand(flat):
    """The template's leaves cut from flat rows (ravel order), not through the wrapper."""
    flat = np.asarray(flat)
    lead = flat.shape[:-1]
    return {"b": flat[..., 0:2], "s": flat[..., 2], "w": flat[..., 3:9].reshape(*lead, 3, 2)}


def _assert_trees_equal(a, b):
    assert jax.tree.structure(a) == jax.tree.structure(b)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        assert np.asarray(x).dtype == np.asarray(y).dtype
        np.testing.assert_array_equal(x, y)


@jax.jit
def _quadratic(tree):
    """Minus the squared distance to TARGET of every member of a pytree batch."""
    return -sum(jnp.sum((x - t) ** 2, axis=tuple(range(1, x.ndim)))
                for x, t in zip(jax.tree.leaves(tree), jax.tree.leaves(TARGET)))


@functools.partial(jax.jit, static_argnums=0)  # a hashable wrapper is a static argument
def _one_step(strategy, key, rewards):
    state = strategy.init(key)
    population, ask_state = strategy.ask(jax.random.fold_in(key, 1), state)
    return state, population, ask_state, strategy.tell(state, ask_state, rewards)


def test_ask_and_tell_are_the_inner_strategys_bit_for_bit():
    inner = _inner()
    rewards = np.random.default_rng(0).normal(size=inner.population_size).astype(np.float32)
    state, population, ask_state, told = _one_step(jpgpe.pytree(inner, TEMPLATE),
                                                   jax.random.key(0), rewards)
    flat_state, flat, flat_ask_state, flat_told = _one_step(inner, jax.random.key(0), rewards)
    assert jax.tree.map(np.shape, population) == {"b": (inner.population_size, 2),
                                                  "s": (inner.population_size,),
                                                  "w": (inner.population_size, 3, 2)}
    _assert_trees_equal(population, _by_hand(flat))
    _assert_trees_equal((state, ask_state, told), (flat_state, flat_ask_state, flat_told))


def test_center_and_the_two_views_round_trip():
    inner = _inner()
    strategy = jpgpe.pytree(inner, TEMPLATE)
    state = jax.jit(strategy.init)(jax.random.key(2))
    _assert_trees_equal(jax.jit(strategy.center)(state), _by_hand(inner.center(state)))
    np.testing.assert_array_equal(strategy.flatten(strategy.center(state)), inner.center(state))
    batch = strategy.unflatten(np.random.default_rng(3).normal(size=(2, 4, 9)).astype(np.float32))  # leading axes
    assert batch["w"].shape == (2, 4, 3, 2)
    _assert_trees_equal(strategy.unflatten(strategy.flatten(batch)), batch)
    states = jax.jit(jax.vmap(strategy.init))(jax.random.split(jax.random.key(4), 3))
    assert strategy.center(states)["w"].shape == (3, 3, 2)


def test_init_starts_at_a_pytree_mean():
    strategy = jpgpe.pytree(jpgpe.PGPE(9, (-1, 1)), TEMPLATE)
    center = strategy.center(jax.jit(strategy.init)(jax.random.key(0), mean=TARGET))
    for got, want in zip(jax.tree.leaves(center), jax.tree.leaves(TARGET)):
        np.testing.assert_allclose(got, want, atol=1e-6)  # the start shifted onto the mean
    mixture = jpgpe.pytree(_inner(), TEMPLATE)
    _assert_trees_equal(jax.jit(mixture.init)(jax.random.key(0), mean=TARGET),
                        jax.jit(mixture.inner.init)(jax.random.key(0),
                                                    mean=mixture.flatten(TARGET)))


def test_leaves_keep_the_templates_dtypes():
    template = {"half": np.zeros(3, jnp.bfloat16), "full": np.zeros(2, jnp.float32)}
    strategy = jpgpe.pytree(jpgpe.PGPE(5, (-1, 1), num_pairs=2), template)
    population, _ = jax.jit(lambda key: strategy.ask(key, strategy.init(key)))(jax.random.key(0))
    assert {k: v.dtype for k, v in population.items()} == {"half": jnp.bfloat16,
                                                           "full": jnp.float32}


@pytest.mark.parametrize("template, error, match", [
    ({"w": np.zeros(9, jnp.int32)}, TypeError, r"leaf \['w'\] must be a floating-point"),
    ({"w": np.zeros(8), "act": "relu"}, TypeError, r"leaf \['act'\] .* got str"),
    ({}, ValueError, "no array leaves"),
    ({"w": np.zeros((2, 4))}, ValueError, "num_params=9 but the template has 8 parameters"),
])
def test_a_bad_template_is_refused(template, error, match):
    with pytest.raises(error, match=match):
        jpgpe.pytree(_inner(), template)


@pytest.mark.parametrize("mean, match", [
    ({"w": np.zeros((3, 2)), "b": np.zeros(2)}, r"missing leaves: \['s'\]"),
    ({**TEMPLATE, "extra": 1.0}, r"unexpected leaves: \['extra'\]"),
    ([np.zeros(2), np.zeros(()), np.zeros((3, 2))], "template's structure"),
    ({**TEMPLATE, "w": np.zeros((2, 3))}, r"mean leaf \['w'\] must have the template's shape"),
    ({**TEMPLATE, "w": np.zeros((4, 3, 2))}, r"mean leaf \['w'\] .* got \(4, 3, 2\)"),
])
def test_a_mean_unlike_the_template_is_refused(mean, match):
    strategy = jpgpe.pytree(_inner(), TEMPLATE)
    with pytest.raises(ValueError, match=match):
        strategy.init(jax.random.key(0), mean=mean)


def test_batches_need_the_same_leading_axes_and_size():
    strategy = jpgpe.pytree(_inner(), TEMPLATE)
    uneven = {"w": np.zeros((5, 3, 2)), "b": np.zeros((4, 2)), "s": np.zeros(4)}
    with pytest.raises(ValueError, match=r"leaf \['w'\] has leading axes \(5,\)"):
        strategy.flatten(uneven)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 9\)"):
        strategy.unflatten(np.zeros((4, 8)))


def test_equal_configurations_hash_and_compare_equal():
    strategy = jpgpe.pytree(_inner(), TEMPLATE)
    same = jpgpe.pytree(_inner(), jax.tree.map(np.ones_like, TEMPLATE))
    specs = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), TEMPLATE)
    assert strategy == same == jpgpe.pytree(_inner(), specs)
    assert hash(strategy) == hash(same)
    others = [jpgpe.pytree(_inner(), {**TEMPLATE, "w": np.zeros((2, 3))}),
              jpgpe.pytree(_inner(), {**TEMPLATE, "s": np.zeros((), jnp.float16)}),
              jpgpe.pytree(_inner(), {**TEMPLATE, "s": np.zeros((1,))}),
              jpgpe.pytree(jpgpe.SysMPGPE(9, (-1, 1), num_pairs=3), TEMPLATE)]
    assert all(other != strategy for other in others)
    assert repr(strategy).startswith("pytree(SysMPGPE(") and "['w']: float32[3, 2]" in repr(strategy)


def test_unwrap_keeps_each_fitness_kind_and_leaves_flat_strategies_alone():
    inner = _inner()
    strategy = jpgpe.pytree(inner, TEMPLATE)

    class Counter:
        def init_state(self, key):
            return np.zeros((), jnp.int32)

        def evaluate(self, tree, key, count):
            return _quadratic(tree), count + 1

    rows = np.random.default_rng(1).normal(size=(inner.population_size + 1, 9))
    want = _quadratic(_by_hand(rows.astype(np.float32)))  # the fitness sees pytree batches
    for fn, kind in [(_quadratic, "plain"), (lambda tree, key: _quadratic(tree), "keyed"),
                     (Counter(), "stateful")]:
        flat_strategy, flat_fn = unwrap(strategy, fn)
        assert flat_strategy is inner and fitness_kinds.kind_of(flat_fn) == kind
        assert unwrap(strategy, fn) == (flat_strategy, flat_fn)
        values, count = fitness_kinds.as_fitness(flat_fn).evaluate(rows, jax.random.key(0), 0)
        np.testing.assert_array_equal(values, want)
        assert count == (1 if kind == "stateful" else 0)
    assert unwrap(inner, _quadratic) == (inner, _quadratic)


def test_optimize_of_a_dict_quadratic_converges_and_reuses_its_programs():
    def run(strategy):
        return jpgpe.optimize(*unwrap(strategy, _quadratic), jax.random.key(0),
                              num_evaluations=3000, num_runs=2, num_log_points=4,
                              progress=False)

    strategy = jpgpe.pytree(jpgpe.PGPE(9, (-1, 1), num_pairs=5), TEMPLATE)
    result = run(strategy)
    before = programs._cached.cache_info()
    again = run(jpgpe.pytree(jpgpe.PGPE(9, (-1, 1), num_pairs=5), TEMPLATE))
    after = programs._cached.cache_info()
    assert (after.hits, after.misses) == (before.hits + 1, before.misses)
    np.testing.assert_array_equal(again.center_params, result.center_params)
    center = strategy.unflatten(result.center_params)            # (runs, *shape) leaves
    assert center["w"].shape == (2, 3, 2)
    for got, want in zip(jax.tree.leaves(center), jax.tree.leaves(TARGET)):
        np.testing.assert_allclose(got, np.broadcast_to(want, got.shape), atol=1e-3)
