"""What each constructor builds: the paper's defaults written out (docs/ALGORITHMS.md), every
argument reaching the strategy and its state, the repr that checkpoints fingerprint, and
the sample axes that ``shard="pairs"`` splits."""
from __future__ import annotations

import math

import jax
import numpy as np
import optax
import pytest

import jpgpe

NAN = float("nan")
# name -> (strategy, its repr, (hyperparameters), population, K)
DEFAULTS = {
    "PGPE": (lambda: jpgpe.PGPE(3),
             "PGPE(num_params=3, init_interval=(-1.0, 1.0), num_components=1, "
             "sampling='symmetric', responsibilities='simplified', num_pairs=1, normalize=True)",
             (0.2, 0.2, 1.0, 0.9, NAN, -math.inf, 1.0, 0.0), 2, 1),
    "PGPE-baseline": (lambda: jpgpe.PGPE(3, sampling="baseline"),
                      "PGPE(num_params=3, init_interval=(-1.0, 1.0), num_components=1, "
                      "sampling='baseline', responsibilities='exact', num_samples=1, "
                      "normalize=True)", (0.2, 0.2, 1.0, 0.9, NAN, -1.0, 1.0, 0.0), 1, 1),
    "MPGPE": (lambda: jpgpe.MPGPE(3),
              "MPGPE(num_params=3, init_interval=(-1.0, 1.0), num_components=10, "
              "sampling='baseline', responsibilities='exact', num_samples=1, normalize=True)",
              (0.2, 0.2, 0.1, 0.9, NAN, -1.0, 1.0, 0.0), 1, 10),
    "SysMPGPE": (lambda: jpgpe.SysMPGPE(3),
                 "SysMPGPE(num_params=3, init_interval=(-1.0, 1.0), num_components=10, "
                 "sampling='symmetric', responsibilities='simplified', num_pairs=1, "
                 "normalize=True)", (0.2, 0.2, 0.1, 0.9, NAN, -math.inf, 1.0, 0.0), 2, 10),
    "MixturePGPE": (lambda: jpgpe.MixturePGPE(3),
                    "MixturePGPE(num_params=3, init_interval=(-1.0, 1.0), num_components=10, "
                    "sampling='symmetric', responsibilities='simplified', num_pairs=1, "
                    "normalize=True)", (0.2, 0.2, 0.1, 0.9, NAN, -math.inf, 1.0, 0.0), 2, 10),
    "ES": (lambda: jpgpe.ES(3),
           "ES(num_params=3, init_interval=(-1.0, 1.0), num_parents=15, num_offspring=100, "
           "recombination='none')",
           (2 / math.sqrt(12), 1 / math.sqrt(6), 1 / math.sqrt(2 * math.sqrt(3)), 1e-10, 20.0),
           100, None),
}


@pytest.mark.parametrize("name", sorted(DEFAULTS))
def test_the_constructors_defaults(name):
    make, text, hp, population, k = DEFAULTS[name]
    s = make()
    assert repr(s) == text
    np.testing.assert_allclose(np.asarray(s.default_hyperparams(), np.float64), hp, rtol=1e-12)
    assert s.population_size == population
    if k is not None:
        assert s.num_components == k
        assert (s.min_std, s.min_weight) == (1e-8, 1e-6)
        assert s.sigma_positive_only is True and s.normalize is True and s.init_std is None
        assert s.optimizer is jpgpe.optimizers.paper_step()
        state = s.init(jax.random.key(0))
        assert state.mixture.means.shape == (k, 3)
        assert int(state.num_updates) == 0 and float(state.baseline) == 0.0
        assert np.isneginf(float(state.best_reward))
    else:
        assert s.recombination == "none"


def test_every_argument_reaches_the_strategy():
    s = jpgpe.MPGPE(4, (-3.0, 5.0), num_components=3, num_samples=5, lr_mu=0.3, lr_sigma=0.4,
                    lr_pi=0.05, baseline_decay=0.5, max_reward=2.0, min_factor=-0.25,
                    sigma_positive_only=False, normalize=True, init_std=0.7, min_std=1e-3,
                    min_weight=1e-4, max_reward_decay=0.95, baseline_update="before",
                    prune_below=0.2, bounded_means=True)
    assert (s.num_params, s.init_interval, s.num_components, s.num_samples) == (4, (-3.0, 5.0), 3, 5)
    assert s.population_size == 5 and s.responsibilities == "exact" and s.sampling == "baseline"
    assert (s.min_std, s.min_weight, s.sigma_positive_only, s.init_std) == (1e-3, 1e-4, False, 0.7)
    assert tuple(s.default_hyperparams()) == (0.3, 0.4, 0.05, 0.5, 2.0, -0.25, 0.95, 0.2)
    assert s.bounded_means and "bounded_means=True" in repr(s)
    assert s.baseline_update == "before" and "baseline_update='before'" in repr(s)
    state = s.init(jax.random.key(0))
    assert state.mixture.means.shape == (3, 4)
    np.testing.assert_allclose(state.mixture.stds, 0.7)
    np.testing.assert_allclose(state.mixture.means[:, 0], [-3 + 4 / 3, 1.0, 5 - 4 / 3], rtol=1e-6)

    s = jpgpe.SysMPGPE(2, (0.0, 1.0), num_components=4, num_pairs=3, lr_mu=0.1, lr_sigma=0.3,
                       lr_pi=0.05, normalize=False, optimizer=optax.adam(1.0))
    assert (s.num_components, s.num_pairs, s.population_size, s.normalize) == (4, 3, 6, False)
    assert s.sampling == "symmetric" and s.responsibilities == "simplified" and not s.fused
    assert tuple(s.default_hyperparams())[:3] == (0.1, 0.3, 0.05)
    assert s.default_hyperparams().min_factor == -math.inf  # no floor without normalisation

    s = jpgpe.PGPE(2, num_pairs=4, lr_mu=0.5, lr_sigma=0.6, sampling="symmetric")
    assert (s.num_pairs, s.population_size, s.num_components) == (4, 8, 1)
    assert tuple(s.default_hyperparams())[:3] == (0.5, 0.6, 1.0)
    s = jpgpe.PGPE(2, sampling="baseline", num_samples=7)
    assert (s.num_samples, s.population_size, s.num_pairs) == (7, 7, 0)

    s = jpgpe.ES(2, (-4.0, 4.0), num_parents=3, num_offspring=9, init_step=0.5, tau_global=0.1,
                 tau_local=0.2, min_step=1e-3, max_step=2.0, recombination="intermediate")
    assert (s.num_parents, s.num_offspring, s.population_size) == (3, 9, 9)
    assert tuple(s.default_hyperparams()) == (0.5, 0.1, 0.2, 1e-3, 2.0)
    state = s.init(jax.random.key(0))
    assert state.parents.shape == (3, 2)
    np.testing.assert_allclose(state.steps, 0.5)


def test_a_mixture_engine_needs_compatible_switches():
    with pytest.raises(ValueError, match=(
            r"^symmetric sampling needs responsibilities='simplified': the full mixture is not "
            r"symmetric about one mean \(paper Sec. II-F\); use sampling='baseline' for exact$")):
        jpgpe.MixturePGPE(2, sampling="symmetric", responsibilities="exact")
    with pytest.raises(ValueError, match="responsibilities must be one of"):
        jpgpe.MixturePGPE(2, sampling="baseline", responsibilities="full")
    with pytest.raises(ValueError, match="num_pairs does not apply to sampling='baseline'"):
        jpgpe.MixturePGPE(2, sampling="baseline", num_pairs=2)
    with pytest.raises(ValueError, match="num_samples does not apply to sampling='symmetric'"):
        jpgpe.MixturePGPE(2, sampling="symmetric", num_samples=2)
    with pytest.raises(TypeError, match=r"^optimizer must be an optax.GradientTransformation "
                                        r"\(e.g. optax.adam\(1.0\)\), got object$"):
        jpgpe.MixturePGPE(2, optimizer=object())
    with pytest.raises(ValueError, match="^num_params must be an integer >= 1, got 0$"):
        jpgpe.SysMPGPE(0)
    with pytest.raises(TypeError, match=r"^hyperparams must be a MixtureHyperparams \(from "
                                        r"SysMPGPE.default_hyperparams\(\)\), got dict$"):
        jpgpe.SysMPGPE(2).init(jax.random.key(0), {"lr_mu": 0.1})
    with pytest.raises(TypeError, match="min_factor must be a real number"):
        jpgpe.MixturePGPE(2, min_factor="low")
    with pytest.raises(ValueError, match="max_reward must be finite"):
        jpgpe.MixturePGPE(2, max_reward=-math.inf)
    with pytest.raises(ValueError, match=r"^max_reward_decay must lie in \[0, 1\], got 1.5$"):
        jpgpe.SysMPGPE(2, max_reward_decay=1.5)
    with pytest.raises(ValueError, match=r"^baseline_update must be one of \['after', 'before'\], "
                                         r"got 'later'$"):
        jpgpe.MPGPE(2, baseline_update="later")
    with pytest.raises(ValueError, match="min_step must be < max_step"):
        jpgpe.ES(2, min_step=1.0, max_step=1.0)
    with pytest.raises(ValueError, match="tau_local must be finite and >= 0"):
        jpgpe.ES(2, tau_local=-0.1)
    with pytest.raises(ValueError, match="init_std must be finite and > 0"):
        jpgpe.SysMPGPE(2, init_std=0.0)
    with pytest.raises(ValueError, match="num_offspring must be an integer >= 1, got 0"):
        jpgpe.ES(2, num_offspring=0)
    with pytest.raises(ValueError, match="num_parents must be an integer >= 1, got 0"):
        jpgpe.ES(2, num_parents=0)
    with pytest.raises(ValueError, match="min_step must be finite and > 0"):
        jpgpe.ES(2, min_step=0.0)
    with pytest.raises(ValueError, match=r"mean must have shape \(2,\) \(num_params\)"):
        jpgpe.ES(2).init(jax.random.key(0), mean=np.zeros(3))
    with pytest.raises(TypeError, match=r"lr_pi does not apply \(use jpgpe.SysMPGPE or "
                                        r"jpgpe.MPGPE for a mixture\)$"):
        jpgpe.PGPE(2, lr_pi=0.1)
    # the front-ends fix their sampling: it is not an option of theirs
    with pytest.raises(TypeError, match="multiple values for keyword argument 'sampling'"):
        jpgpe.SysMPGPE(2, sampling="baseline")
    with pytest.raises(TypeError, match="multiple values for keyword argument 'sampling'"):
        jpgpe.MPGPE(2, sampling="symmetric")
    for bad in (-0.1, 1.0):
        with pytest.raises(ValueError, match=r"min_weight must lie in \[0, 1\)"):
            jpgpe.SysMPGPE(2, min_weight=bad)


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
    lambda d: jpgpe.PGPE(3, num_pairs=2, dtype=d),
    lambda d: jpgpe.PGPE(3, sampling="baseline", num_samples=2, dtype=d),
    lambda d: jpgpe.MPGPE(3, num_components=3, num_samples=2, dtype=d),
    lambda d: jpgpe.SysMPGPE(3, num_components=3, dtype=d),
    lambda d: jpgpe.SysMPGPE(3, num_components=3, num_pairs=2, dtype=d),
], ids=["PGPE", "PGPE-baseline", "MPGPE", "SysMPGPE", "SysMPGPE-2pairs"])
def test_a_strategy_keeps_its_dtype(make):
    """Under x64 a float32 strategy stays float32 (state, population, ask state, the new
    state), and a float64 one float64."""
    with jax.enable_x64(True):
        for dtype in (np.float32, np.float64):
            s = make(dtype)
            state = s.init(jax.random.key(0))
            population, ask = s.ask(jax.random.key(1), state)
            new = s.tell(state, ask, np.arange(s.population_size, dtype=dtype))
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
    assert np.isneginf(jpgpe.PGPE(3, sampling="baseline", normalize=False)
                       .default_hyperparams().min_factor)
    built = paper.build(name, 3, (-1.0, 1.0))
    assert built.default_hyperparams().min_factor == paper.PAPER_MIN_FACTOR == -1.0
    assert paper.build(name, 3, (-1.0, 1.0), min_factor=-0.5).default_hyperparams().min_factor == -0.5
    fig = paper.FIGURES["fig2"].strategy(name, num_params=3)
    assert fig.default_hyperparams().min_factor == -1.0
