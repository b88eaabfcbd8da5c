"""What each constructor builds: the paper's defaults written out (docs/ALGORITHMS.md), every
argument reaching the strategy and its state, the repr and fingerprint that checkpoints
compare, the 1.0 contract (frozen, hashable, at most 12 options, scalars only) and the
sample axes that ``shard="pairs"`` splits."""
from __future__ import annotations

import dataclasses
import json
import math

import jax
import numpy as np
import pytest

import jpgpe
from jpgpe.loop.programs import programs

NAN = float("nan")
#: the option budget of every registered strategy (constructor fields)
MAX_OPTIONS = 12
# name -> (strategy, its repr, (hyperparameters), population, K)
DEFAULTS = {
    "PGPE": (lambda: jpgpe.PGPE(3), "PGPE(num_params=3)",
             (0.2, 0.2, 1.0, NAN, -math.inf), 2, 1),
    "PGPE-baseline": (lambda: jpgpe.PGPE(3, sampling="baseline"),
                      "MPGPE(num_params=3, num_components=1)", (0.2, 0.2, 0.1, NAN, -1.0), 1, 1),
    "MPGPE": (lambda: jpgpe.MPGPE(3), "MPGPE(num_params=3)", (0.2, 0.2, 0.1, NAN, -1.0), 1, 10),
    "SysMPGPE": (lambda: jpgpe.SysMPGPE(3), "SysMPGPE(num_params=3)",
                 (0.2, 0.2, 0.1, NAN, -math.inf), 2, 10),
    "ES": (lambda: jpgpe.ES(3), "ES(num_params=3)",
           (2 / math.sqrt(12), 1 / math.sqrt(6), 1 / math.sqrt(2 * math.sqrt(3)), 1e-10, 20.0),
           100, None),
}
#: every registered example configuration, as (name, constructor keywords)
EXAMPLES = [(name, dict(kwargs)) for name, entry in jpgpe.registered().items()
            for kwargs in entry.examples.values()]
EXAMPLE_IDS = [f"{name}-{suffix or 'main'}" for name, entry in jpgpe.registered().items()
               for suffix in entry.examples]


def example(name, kwargs, **changes):
    args = {"num_params": 6, "init_interval": (-2.0, 2.0), **kwargs, **changes}
    return jpgpe.registered()[name].cls(**args)


@pytest.mark.parametrize("name", sorted(DEFAULTS))
def test_the_constructors_defaults(name):
    make, text, hp, population, k = DEFAULTS[name]
    s = make()
    assert repr(s) == text
    np.testing.assert_allclose(np.asarray(s.default_hyperparams(), np.float64), hp, rtol=1e-12)
    assert s.population_size == population
    if k is not None:
        assert s.num_components == k
        assert s.sigma_positive_only is True and s.init_std is None
        state = s.init(jax.random.key(0))
        assert state.mixture.means.shape == (k, 3)
        assert int(state.num_updates) == 0 and float(state.baseline) == 0.0
        assert np.isneginf(float(state.best_reward))
    else:
        assert s.recombination == "none"


def test_every_argument_reaches_the_strategy():
    s = jpgpe.MPGPE(4, (-3.0, 5.0), num_components=3, num_samples=5, lr_mu=0.3, lr_sigma=0.4,
                    lr_pi=0.05, max_reward=2.0, min_factor=-0.25, sigma_positive_only=False,
                    init_std=0.7)
    assert (s.num_params, s.init_interval, s.num_components, s.num_samples) == (4, (-3.0, 5.0), 3, 5)
    assert s.population_size == 5
    assert (s.sigma_positive_only, s.init_std) == (False, 0.7)
    assert tuple(s.default_hyperparams()) == (0.3, 0.4, 0.05, 2.0, -0.25)
    assert repr(s) == ("MPGPE(num_params=4, init_interval=(-3.0, 5.0), num_components=3, "
                       "lr_mu=0.3, lr_sigma=0.4, lr_pi=0.05, max_reward=2.0, min_factor=-0.25, "
                       "sigma_positive_only=False, init_std=0.7, num_samples=5)")
    state = s.init(jax.random.key(0))
    assert state.mixture.means.shape == (3, 4)
    np.testing.assert_allclose(state.mixture.stds, 0.7)
    np.testing.assert_allclose(state.mixture.means[:, 0], [-3 + 4 / 3, 1.0, 5 - 4 / 3], rtol=1e-6)

    s = jpgpe.SysMPGPE(2, (0.0, 1.0), num_components=4, num_pairs=3, lr_mu=0.1, lr_sigma=0.3,
                       lr_pi=0.05)
    assert (s.num_components, s.num_pairs, s.population_size) == (4, 3, 6) and not s.fused
    assert tuple(s.default_hyperparams())[:3] == (0.1, 0.3, 0.05)
    assert s.default_hyperparams().min_factor == -math.inf  # symmetric pairs: no floor

    s = jpgpe.SysMPGPE(2, (-4.0, 2.0), init_std="interval")
    np.testing.assert_allclose(s.init(jax.random.key(0)).mixture.stds, 6 / math.sqrt(12),
                               rtol=1e-6)

    s = jpgpe.PGPE(2, num_pairs=4, lr_mu=0.5, lr_sigma=0.6, sampling="symmetric")
    assert (s.num_pairs, s.population_size, s.num_components) == (4, 8, 1)
    assert tuple(s.default_hyperparams())[:3] == (0.5, 0.6, 1.0)
    s = jpgpe.PGPE(2, sampling="baseline", num_samples=7)
    assert type(s) is jpgpe.MPGPE
    assert (s.num_samples, s.population_size, s.num_components) == (7, 7, 1)

    s = jpgpe.ES(2, (-4.0, 4.0), num_parents=3, num_offspring=9, init_step=0.5, tau_global=0.1,
                 tau_local=0.2, min_step=1e-3, max_step=2.0, recombination="intermediate")
    assert (s.num_parents, s.num_offspring, s.population_size) == (3, 9, 9)
    assert tuple(s.default_hyperparams()) == (0.5, 0.1, 0.2, 1e-3, 2.0)
    state = s.init(jax.random.key(0))
    assert state.parents.shape == (3, 2)
    np.testing.assert_allclose(state.steps, 0.5)


def test_bad_arguments_fail_with_messages_that_say_why():
    with pytest.raises(TypeError, match="optimizer"):  # removed in 1.0 (the plain step only)
        jpgpe.SysMPGPE(2, optimizer=object())
    with pytest.raises(ValueError, match="^num_params must be an integer >= 1, got 0$"):
        jpgpe.SysMPGPE(0)
    with pytest.raises(TypeError, match=r"^hyperparams must be a MixtureHyperparams \(from "
                                        r"SysMPGPE.default_hyperparams\(\)\), got dict$"):
        jpgpe.SysMPGPE(2).init(jax.random.key(0), {"lr_mu": 0.1})
    with pytest.raises(TypeError, match="min_factor must be a real number"):
        jpgpe.MPGPE(2, min_factor="low")
    with pytest.raises(ValueError, match="max_reward must be finite"):
        jpgpe.SysMPGPE(2, max_reward=-math.inf)
    with pytest.raises(ValueError, match="^lr_mu must be finite and > 0, got 0.0$"):
        jpgpe.SysMPGPE(2, lr_mu=0.0)
    with pytest.raises(TypeError, match="^sigma_positive_only must be True or False, got 1$"):
        jpgpe.MPGPE(2, sigma_positive_only=1)
    with pytest.raises(ValueError, match="min_step must be < max_step"):
        jpgpe.ES(2, min_step=1.0, max_step=1.0)
    with pytest.raises(ValueError, match="tau_local must be finite and >= 0"):
        jpgpe.ES(2, tau_local=-0.1)
    with pytest.raises(ValueError, match="num_offspring must be an integer >= 1, got 0"):
        jpgpe.ES(2, num_offspring=0)
    with pytest.raises(ValueError, match="num_parents must be an integer >= 1, got 0"):
        jpgpe.ES(2, num_parents=0)
    with pytest.raises(ValueError, match="min_step must be finite and > 0"):
        jpgpe.ES(2, min_step=0.0)
    with pytest.raises(ValueError, match=r"mean must have shape \(2,\) \(num_params\)"):
        jpgpe.ES(2).init(jax.random.key(0), mean=np.zeros(3))


@pytest.mark.parametrize("init_std, error, message", [
    (0.0, ValueError, "^init_std must be finite and > 0, got 0.0$"),
    (-1.0, ValueError, "^init_std must be finite and > 0, got -1.0$"),
    (math.nan, ValueError, "^init_std must be finite and > 0, got nan$"),
    ("wide", ValueError, r"^init_std must be None, a number > 0 or 'interval', got 'wide'$"),
])
def test_a_bad_init_std_fails(init_std, error, message):
    for cls in (jpgpe.SysMPGPE, jpgpe.MPGPE, jpgpe.PGPE):
        with pytest.raises(error, match=message):
            cls(2, init_std=init_std)


@pytest.mark.parametrize("cls", [jpgpe.SysMPGPE, jpgpe.PGPE])
def test_a_bad_num_pairs_fails(cls):
    with pytest.raises(ValueError, match="^num_pairs must be an integer >= 1, got 0$"):
        cls(2, num_pairs=0)
    with pytest.raises(TypeError, match=r"^num_pairs must be an integer >= 1, got 1.5 \(float\)$"):
        cls(2, num_pairs=1.5)
    with pytest.raises(TypeError, match=r"^num_pairs must be an integer >= 1, got True \(bool\)$"):
        cls(2, num_pairs=True)


def test_pgpe_has_one_gaussian_and_its_sampling_picks_the_estimator():
    for name, value in (("lr_pi", 0.1), ("num_components", 3)):
        with pytest.raises(TypeError, match=rf"^PGPE has one Gaussian per parameter: {name} does "
                                            r"not apply \(use jpgpe.SysMPGPE or jpgpe.MPGPE for "
                                            r"a mixture\)$"):
            jpgpe.PGPE(2, **{name: value})
        with pytest.raises(TypeError, match=f"{name} does not apply"):
            jpgpe.PGPE(2, sampling="baseline", **{name: value})
    with pytest.raises(ValueError, match=r"^num_pairs does not apply to sampling='baseline'; use "
                                         r"num_samples"):
        jpgpe.PGPE(2, sampling="baseline", num_pairs=2)
    with pytest.raises(ValueError, match=r"^num_samples does not apply to sampling='symmetric'; "
                                         r"use num_pairs"):
        jpgpe.PGPE(2, num_samples=2)
    with pytest.raises(ValueError, match=r"^sampling must be one of \['symmetric', 'baseline'\], "
                                         r"got 'exact'$"):
        jpgpe.PGPE(2, sampling="exact")
    baseline = jpgpe.PGPE(3, sampling="baseline", num_samples=3)
    assert baseline == jpgpe.MPGPE(3, num_components=1, num_samples=3)
    assert hash(baseline) == hash(jpgpe.MPGPE(3, num_components=1, num_samples=3))
    assert jpgpe.PGPE(3) != jpgpe.SysMPGPE(3, num_components=1, lr_pi=1.0)  # another class


@pytest.mark.parametrize("cls, name, value", [
    (jpgpe.SysMPGPE, "sampling", "baseline"), (jpgpe.MPGPE, "sampling", "symmetric"),
    (jpgpe.MPGPE, "num_pairs", 2), (jpgpe.SysMPGPE, "num_samples", 2),
    (jpgpe.SysMPGPE, "normalize", False), (jpgpe.MPGPE, "responsibilities", "simplified"),
    (jpgpe.SysMPGPE, "dtype", np.float32), (jpgpe.MPGPE, "baseline_decay", 0.5),
    (jpgpe.SysMPGPE, "prune_below", 0.1), (jpgpe.SysMPGPE, "bounded_means", True),
    (jpgpe.SysMPGPE, "min_std", 1e-3), (jpgpe.ES, "dtype", np.float32),
])
def test_the_estimator_is_the_class_and_removed_options_are_gone(cls, name, value):
    """The class fixes its estimator; the options that 1.0 removed are unknown keywords."""
    with pytest.raises(TypeError, match=f"unexpected keyword argument '{name}'"):
        cls(2, **{name: value})


@pytest.mark.parametrize("cls, name", [
    (jpgpe.SysMPGPE, "lr_mu"), (jpgpe.SysMPGPE, "lr_pi"), (jpgpe.MPGPE, "max_reward"),
    (jpgpe.MPGPE, "min_factor"), (jpgpe.PGPE, "lr_sigma"), (jpgpe.ES, "init_step"),
    (jpgpe.ES, "tau_global"),
])
def test_arrays_in_the_constructor_point_to_hyperparams(cls, name):
    """A constructor takes one number per option; per-run values go through hyperparams."""
    with pytest.raises(TypeError, match=rf"^{name} must be one number in the constructor, got "
                                        rf"shape \(2,\); pass per-run values as optimize\(\.\.\., "
                                        rf"hyperparams=strategy.default_hyperparams\(\)"
                                        rf"._replace\({name}=values\)\)$"):
        cls(2, **{name: np.array([0.1, 0.2])})
    s = cls(2, **{name: np.float32(0.25)})  # a NumPy scalar is one number
    assert type(getattr(s, name)) is float and getattr(s, name) == 0.25


@pytest.mark.parametrize("name, kwargs", EXAMPLES, ids=EXAMPLE_IDS)
def test_a_strategy_is_frozen_and_hashable(name, kwargs):
    s = example(name, kwargs)
    for field in dataclasses.fields(s):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(s, field.name, getattr(s, field.name))
    twin = example(name, kwargs)
    assert s == twin and hash(s) == hash(twin) and s is not twin
    assert repr(s) == repr(twin) and s.fingerprint() == twin.fingerprint()
    assert {s: 1}[twin] == 1


def _fitness(x):
    return -jax.numpy.sum(x**2)


@pytest.mark.parametrize("name, kwargs", EXAMPLES, ids=EXAMPLE_IDS)
def test_equal_strategies_share_their_compiled_programs(name, kwargs):
    a, b = example(name, kwargs), example(name, kwargs)
    first = programs(a, _fitness, 1.0, None, 2, 1)
    assert programs(b, _fitness, 1.0, None, 2, 1) is first
    other = example(name, kwargs, init_interval=(-3.0, 3.0))
    assert programs(other, _fitness, 1.0, None, 2, 1) is not first


@pytest.mark.parametrize("name, kwargs", EXAMPLES, ids=EXAMPLE_IDS)
def test_the_fingerprint_is_json_and_names_every_field(name, kwargs):
    s = example(name, kwargs)
    fp = s.fingerprint()
    assert json.loads(json.dumps(fp)) == fp
    assert fp["strategy"] == type(s).__name__
    assert set(fp) == {"strategy"} | {f.name for f in dataclasses.fields(s)}
    changed = {"num_params": 7, "init_interval": (-3.0, 3.0)}
    changed.update({"lr_mu": 0.05, "max_reward": 1.0, "sigma_positive_only": False,
                    "init_std": 0.3} if hasattr(s, "num_components") else
                   {"min_step": 1e-6, "recombination": "intermediate"})
    for field, value in changed.items():
        other = example(name, kwargs, **{field: value})
        assert other.fingerprint() != fp and other != s, field
        assert other.fingerprint()[field] != fp[field], field


@pytest.mark.parametrize("name", list(jpgpe.registered()))
def test_every_registered_strategy_keeps_the_option_budget(name):
    cls = jpgpe.registered()[name].cls
    fields = [f.name for f in dataclasses.fields(cls)]
    assert len(fields) <= MAX_OPTIONS, (name, fields)
    assert fields[:2] == ["num_params", "init_interval"]


@pytest.mark.parametrize("make, axes", [
    (lambda: jpgpe.SysMPGPE(3, num_components=2, num_pairs=4), {"population": 8, "pairs": 4}),
    (lambda: jpgpe.PGPE(3, num_pairs=2), {"population": 4, "pairs": 2}),
    (lambda: jpgpe.MPGPE(3, num_components=2, num_samples=5), {"population": 5}),
    (lambda: jpgpe.ES(3, num_parents=2, num_offspring=6), {"population": 6}),
])
def test_sample_axes_name_the_leading_axis_of_every_ask_leaf(make, axes):
    """``shard="pairs"`` splits each ask-state leaf along the axis its name gives: the
    leaf's leading size must be that axis's size."""
    s = make()
    assert s.sample_axes() == axes
    state = s.init(jax.random.key(0))
    population, ask = s.ask(jax.random.key(1), state)
    assert population.shape[0] == axes["population"]
    names = jax.tree.leaves(s.ask_state_axes(ask))
    leaves = jax.tree.leaves(ask)
    assert len(names) == len(leaves) > 0
    for name, leaf in zip(names, leaves):
        assert leaf.shape[0] == axes[name], (name, leaf.shape)
    assert set(names) == ({"pairs"} if "pairs" in axes else {"population"})


@pytest.mark.parametrize("make", [
    lambda: jpgpe.PGPE(3, num_pairs=2),
    lambda: jpgpe.PGPE(3, sampling="baseline", num_samples=2),
    lambda: jpgpe.MPGPE(3, num_components=3, num_samples=2),
    lambda: jpgpe.SysMPGPE(3, num_components=3),
    lambda: jpgpe.SysMPGPE(3, num_components=3, num_pairs=2),
], ids=["PGPE", "PGPE-baseline", "MPGPE", "SysMPGPE", "SysMPGPE-2pairs"])
def test_a_strategy_uses_jaxs_default_float(make):
    """States, populations, ask states and the new state are float32, or float64 under x64
    (``strategy.dtype``), with float32 or float64 rewards alike."""
    for x64, dtype in ((False, np.float32), (True, np.float64)):
        with jax.enable_x64(x64):
            s = make()
            assert np.dtype(s.dtype) == np.dtype(dtype)
            state = s.init(jax.random.key(0))
            population, ask = s.ask(jax.random.key(1), state)
            for rewards in (np.arange(s.population_size, dtype=np.float32),
                            np.arange(s.population_size, dtype=np.float64)):
                new = s.tell(state, ask, rewards)
                floats = [x for x in jax.tree.leaves((state, population, ask, new))
                          if np.issubdtype(x.dtype, np.floating)]
                assert {np.dtype(x.dtype) for x in floats} == {np.dtype(dtype)}, s


@pytest.mark.parametrize("name", ["PGPE", "SysMPGPE", "MPGPE"])
def test_the_paper_protocol_keeps_the_papers_factor_floor(name):
    """The constructors' default has no floor with symmetric sampling (−1 with baseline
    sampling); paper.build (every figure) keeps the author's −1 unless asked otherwise."""
    from jpgpe import presets
    from experiments import paper

    default = presets.ALGORITHMS[name](3).default_hyperparams().min_factor
    assert default == (-1.0 if name == "MPGPE" else -math.inf)
    assert jpgpe.PGPE(3, sampling="baseline").default_hyperparams().min_factor == -1.0
    built = paper.build(name, 3, (-1.0, 1.0))
    assert built.default_hyperparams().min_factor == paper.PAPER_MIN_FACTOR == -1.0
    assert paper.build(name, 3, (-1.0, 1.0), min_factor=-0.5).default_hyperparams().min_factor == -0.5
    fig = paper.FIGURES["fig2"].strategy(name, num_params=3)
    assert fig.default_hyperparams().min_factor == -1.0


@pytest.mark.parametrize("cls,field", [(jpgpe.SysMPGPE, "num_pairs"), (jpgpe.PGPE, "num_pairs"),
                                       (jpgpe.MPGPE, "num_samples")])
def test_sample_counts_are_stored_as_python_ints(cls, field):
    """A NumPy integer is stored as the int it stands for: the strategy equals, hashes and
    fingerprints like the one built from the int (JSON has no NumPy integers)."""
    given = cls(6, (-1.0, 1.0), **{field: np.int64(4)})
    plain = cls(6, (-1.0, 1.0), **{field: 4})
    assert type(getattr(given, field)) is int
    assert json.dumps(given.fingerprint()) == json.dumps(plain.fingerprint())
    assert given == plain and hash(given) == hash(plain)
