"""One contract for every strategy: jit, vmap over runs and hyperparameters, determinism,
invariants over long random-reward runs, the non-finite policy. The contract tests of one
strategy share its compiled programs (``compiled``)."""
import functools
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe import distributions as dist

N = 3

# one worker: the tests of a strategy share its compiled programs
pytestmark = pytest.mark.xdist_group("strategies")


def _examples():
    """name -> constructor of a small instance, for every example of every registered
    strategy (jpgpe.register(..., examples=)): adding a strategy adds its contract tests.
    An example equal to an earlier one is the same strategy and is tested once
    (``PGPE(sampling="baseline")`` is ``MPGPE(num_components=1)``, MPGPE's K1 example)."""
    out, seen = {}, []
    for name, entry in jpgpe.registered().items():
        for suffix, kwargs in entry.examples.items():
            make = lambda cls=entry.cls, kw=dict(kwargs), **extra: cls(N, (-2.0, 2.0), **kw, **extra)
            if make() not in seen:
                seen.append(make())
                out[f"{name}-{suffix}" if suffix else name] = make
    return out


REGISTRY = _examples()


def rates(name, lr_mu, lr_sigma, lr_pi):
    """Step sizes for a registry entry (PGPE has no α_π)."""
    return dict(lr_mu=lr_mu, lr_sigma=lr_sigma, **({} if name.startswith("PGPE") else {"lr_pi": lr_pi}))


def test_registry_covers_every_strategy_and_each_protocol_verb():
    assert set(jpgpe.STRATEGIES) == {"PGPE", "MPGPE", "SysMPGPE", "ES"}
    assert {type(make()).__name__ for make in REGISTRY.values()} == set(jpgpe.STRATEGIES)
    for entry in jpgpe.registered().values():
        assert not getattr(entry.cls, "__abstractmethods__", None), entry.name


def test_register_refuses_what_is_not_a_strategy_and_name_clashes():
    with pytest.raises(TypeError, match="Strategy subclass"):
        jpgpe.register()(dict)
    clash = type("PGPE", (jpgpe.SysMPGPE,), {})
    with pytest.raises(ValueError, match="registered already"):
        jpgpe.register()(clash)
    assert jpgpe.registered()["PGPE"].cls is jpgpe.PGPE


def test_register_records_the_class_its_names_and_examples():
    from jpgpe import strategy as protocol
    made = [type(name, (jpgpe.SysMPGPE,), {}) for name in ("TmpNamed", "TmpPlain")]
    try:
        jpgpe.register(label="tmp label", slug="tmp_slug",
                       examples={"": {"num_pairs": 2}, "big": {"num_pairs": 5}})(made[0])
        jpgpe.register()(made[1])
        named, plain = (jpgpe.registered()[c.__name__] for c in made)
        assert named.cls is made[0] and named.name == "TmpNamed"
        assert (named.label, named.slug) == ("tmp label", "tmp_slug")
        assert {k: dict(v) for k, v in named.examples.items()} == {
            "": {"num_pairs": 2}, "big": {"num_pairs": 5}}
        assert plain.cls is made[1] and (plain.label, plain.slug) == ("TmpPlain", "tmpplain")
        assert {k: dict(v) for k, v in plain.examples.items()} == {"": {}}
        assert jpgpe.register()(made[1]) is made[1]  # the same class again: no clash
    finally:
        for c in made:
            protocol._REGISTRY.pop(c.__name__, None)
    assert "TmpNamed" not in jpgpe.registered()


def test_a_strategy_missing_a_verb_cannot_be_built():
    class NoCenter(jpgpe.Strategy):
        population_size = 2

        def default_hyperparams(self):
            return ()

        def init(self, key, hyperparams=None, mean=None):
            return ()

        def ask(self, key, state):
            return jnp.zeros((2, 1)), ()

    with pytest.raises(TypeError, match="center"):
        NoCenter()


def sphere(x):
    return -jnp.sum((x - 0.7) ** 2, axis=-1)


def run_updates(strategy, key, num_updates, hyperparams=None, fitness=sphere):
    """The library's bare ask/evaluate/tell loop; returns the final state."""
    state = strategy.init(jax.random.fold_in(key, 0), hyperparams)
    return jpgpe.loop.bare_loop(strategy, fitness, num_updates)(state, jax.random.fold_in(key, 1))


UPDATES = 10  # of the contract tests' runs


@functools.lru_cache(maxsize=None)
def compiled(strategy):
    """One strategy's jitted verbs and runs of UPDATES updates, ``run(key, hyperparams)``,
    alone and vmapped over both (``runs``: a key and a hyperparameter set per run, as
    optimize runs them)."""
    run = jax.jit(lambda key, hp: run_updates(strategy, key, UPDATES, hp))
    return SimpleNamespace(init=jax.jit(strategy.init), ask=jax.jit(strategy.ask),
                           tell=jax.jit(strategy.tell), run=run, runs=jax.jit(jax.vmap(run)))


def per_run(tree, runs=3):
    """``tree`` (keys or hyperparameters) repeated along a new run axis, each leaf of its own
    dtype (not weakly typed: every call traces ``runs`` the same way)."""
    def repeat(x):
        x = jnp.asarray(x)
        return jnp.broadcast_to(x.astype(x.dtype) if jnp.issubdtype(x.dtype, jnp.number)
                                else x, (runs, *x.shape))
    return jax.tree.map(repeat, tree)


@pytest.fixture(params=sorted(REGISTRY))
def name(request):
    return request.param


def leaves_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_ask_shapes_and_tell_under_jit(name):
    s = REGISTRY[name]()
    c = compiled(s)
    state = c.init(jax.random.key(0))
    pop, ask = c.ask(jax.random.key(1), state)
    assert pop.shape == (s.population_size, N)
    new = c.tell(state, ask, sphere(pop))
    assert jax.tree.structure(new) == jax.tree.structure(state)
    assert s.center(new).shape == (N,)


def test_same_seed_same_result_and_seed_matters(name):
    s = REGISTRY[name]()
    f = functools.partial(compiled(s).run, hp=s.default_hyperparams())
    a, b, c = f(jax.random.key(3)), f(jax.random.key(3)), f(jax.random.key(4))
    leaves_equal(a, b)
    assert not np.array_equal(np.asarray(s.center(a)), np.asarray(s.center(c)))


def test_vmapped_runs_equal_runs_one_by_one(name):
    s = REGISTRY[name]()
    c, hp = compiled(s), s.default_hyperparams()
    keys = jax.random.split(jax.random.key(5), 3)
    batched = c.runs(keys, per_run(hp))
    for i, k in enumerate(keys):
        single = c.run(k, hp)
        for x, y in zip(jax.tree.leaves(batched), jax.tree.leaves(single)):
            np.testing.assert_allclose(np.asarray(x)[i], np.asarray(y), rtol=1e-5, atol=1e-6)


def test_vmap_over_learning_rates_is_one_sweep(name):
    """The first hyperparameter (a step size: α_μ, the ES's initial step) swept in one vmap."""
    s = REGISTRY[name]()
    field = s.default_hyperparams()._fields[0]
    values = jnp.array([0.05, 0.1, 0.4])
    hp = s.default_hyperparams()
    hps = per_run(hp)._replace(**{field: values})
    key, c = jax.random.key(6), compiled(s)
    swept = c.runs(per_run(key), hps)
    for i, v in enumerate(values):
        single = c.run(key, hp._replace(**{field: float(v)}))
        np.testing.assert_allclose(np.asarray(s.center(jax.tree.map(lambda x: x[i], swept))),
                                   np.asarray(s.center(single)), rtol=1e-5, atol=1e-6)
    centers = np.asarray(jax.vmap(s.center)(swept))
    assert not np.allclose(centers[0], centers[2])  # the hyperparameter reached the update


# The long-run invariants (π on the simplex, σ > 0 and finite at every update, under Cauchy,
# ±1e30, alternating, plateau, non-finite and drifting rewards) are tests/test_invariants.py.


def test_the_update_is_the_papers_plain_step():
    """One symmetric PGPE update by hand (Eq. 14-16 with m = best seen) vs the strategy."""
    s = jpgpe.PGPE(3, (-1.0, 1.0), lr_mu=0.2, lr_sigma=0.1)
    state = s.init(jax.random.key(0))
    state = state._replace(baseline=jnp.asarray(1.0), num_updates=jnp.asarray(5),
                           best_reward=jnp.asarray(4.0))
    pop, ask = s.ask(jax.random.key(1), state)
    rp, rm = 3.0, 2.0
    new = s.tell(state, ask, jnp.array([rp, rm]))
    mu, sd = np.asarray(state.mixture.means[0]), np.asarray(state.mixture.stds[0])
    eps = np.asarray(ask.perturbations[0])
    m, b = 4.0, 1.0
    f_mu = (rp - rm) / (2 * m - rp - rm)
    f_sp = ((rp + rm) / 2 - b) / (m - b)
    np.testing.assert_allclose(new.mixture.means[0], mu + 0.2 * f_mu * eps, rtol=1e-6)
    np.testing.assert_allclose(new.mixture.stds[0], sd + 0.1 * f_sp * (eps**2 - sd**2) / sd, rtol=1e-6)
    np.testing.assert_allclose(new.baseline, 0.9 * b + 0.1 * (rp + rm) / 2, rtol=1e-6)


def test_sys_mpgpe_updates_only_the_chosen_components():
    s = jpgpe.SysMPGPE(4, (-1.0, 1.0), num_components=5)
    state = s.init(jax.random.key(0))._replace(num_updates=jnp.asarray(3), baseline=jnp.asarray(0.0))
    pop, ask = s.ask(jax.random.key(2), state)
    new = s.tell(state, ask, jnp.array([2.0, 1.0]))
    changed = np.asarray(new.mixture.means != state.mixture.means)
    chosen = np.asarray(dist.component_mask(ask.components, 5))[0]
    np.testing.assert_array_equal(changed, chosen)
    # π of the chosen component grew (positive factor) and every column still sums to 1
    w_old, w_new = np.asarray(state.mixture.weights), np.asarray(new.mixture.weights)
    assert np.all(w_new[chosen] > w_old[chosen])
    np.testing.assert_allclose(w_new.sum(0), 1.0, rtol=1e-6)


def test_mpgpe_update_is_eq17_with_exact_responsibilities():
    with jax.enable_x64(True):
        s = jpgpe.MPGPE(3, (-1.0, 1.0), num_components=4, lr_mu=0.1, lr_sigma=0.05, lr_pi=0.02)
        state = s.init(jax.random.key(0))._replace(
            num_updates=jnp.asarray(2), baseline=jnp.asarray(1.0), best_reward=jnp.asarray(3.0))
        pop, ask = s.ask(jax.random.key(1), state)
        r = 2.0
        new = s.tell(state, ask, jnp.array([r]))
        mix = state.mixture
        l = np.asarray(dist.responsibilities(mix, pop[0]))
        f = (r - 1.0) / (3.0 - 1.0)
        th, mu, sd, w = np.asarray(pop[0]), np.asarray(mix.means), np.asarray(mix.stds), np.asarray(mix.weights)
        np.testing.assert_allclose(new.mixture.means, mu + 0.1 * f * l * (th - mu), rtol=1e-12)
        np.testing.assert_allclose(new.mixture.stds, sd + 0.05 * f * l * ((th - mu) ** 2 - sd**2) / sd, rtol=1e-12)
        w_new = w + 0.02 * f * l
        np.testing.assert_allclose(new.mixture.weights, w_new / w_new.sum(0), rtol=1e-12)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_rewards_count_as_worst_of_batch(name, bad):
    s = REGISTRY[name]()
    c = compiled(s)
    state = c.run(jax.random.key(0), s.default_hyperparams())
    pop, ask = c.ask(jax.random.key(1), state)
    r = np.asarray(sphere(pop))
    dirty = r.copy()
    dirty[1] = bad
    clean = r.copy()
    clean[1] = np.delete(r, 1).min()
    a = c.tell(state, ask, jnp.asarray(dirty))
    b = c.tell(state, ask, jnp.asarray(clean))
    leaves_equal(a, b)
    for leaf in jax.tree.leaves(a._replace(hyperparams=None)):
        assert np.all(np.isfinite(np.asarray(leaf, np.float64)))


def test_all_nonfinite_batch_leaves_state_unchanged(name):
    s = REGISTRY[name]()
    c = compiled(s)
    state = c.run(jax.random.key(0), s.default_hyperparams())
    pop, ask = c.ask(jax.random.key(1), state)
    new = c.tell(state, ask, jnp.full((s.population_size,), jnp.nan))
    leaves_equal(new, state)


def test_thousands_of_pairs_work():
    s = jpgpe.SysMPGPE(50, (-5.12, 5.12), num_pairs=5000)
    state = s.init(jax.random.key(0))
    pop, ask = jax.jit(s.ask)(jax.random.key(1), state)
    assert pop.shape == (10_000, 50)
    new = jax.jit(s.tell)(state, ask, sphere(pop))
    assert np.all(np.isfinite(np.asarray(new.mixture.means)))
