"""``pair_rule``: how the pairs of one symmetric update combine (issue 14, item 4).

At one pair every rule is today's update bit for bit; the default is ``"mean"``; on a
hand-made batch with one lucky pair, ``"sum"`` moves μ by that pair's one-pair step,
``"mean"`` by 1/P of it and ``"sqrt"`` by 1/√P; ``"sequential"`` is one one-pair update per
pair in turn; bad values raise eagerly with the allowed ones.
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jpgpe
from jpgpe.distributions import Mixture
from jpgpe.mixture_pgpe import PAIR_RULES, SymmetricAsk

RULES = sorted(PAIR_RULES)


def make(rule, *, k=3, pairs=1, optimizer=None, n=2):
    return jpgpe.MixturePGPE(n, (-2.0, 2.0), num_components=k, num_pairs=pairs,
                             pair_rule=rule, lr_mu=0.05, lr_sigma=0.025, lr_pi=0.025,
                             optimizer=optimizer)


def run_updates(s, steps=6, seed=0):
    """``steps`` ask/tell updates on a fixed reward function; the final state."""
    state = s.init(jax.random.key(seed))
    tell = jax.jit(s.tell)
    for i in range(steps):
        pop, ask = s.ask(jax.random.key(100 + i), state)
        rewards = -jnp.sum((pop - 0.7) ** 2, axis=1) + jnp.sin(3 * pop[:, 0])
        state = tell(state, ask, rewards)
    return state


@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("dense", [False, True])
def test_one_pair_every_rule_is_todays_update(k, dense):
    optimizer = optax.sgd(1.0) if dense else None
    ref = run_updates(make("mean", k=k, optimizer=optimizer))
    for rule in RULES:
        s = make(rule, k=k, optimizer=optimizer)
        assert s.fused is not dense
        got = run_updates(s)
        for a, b in zip(jax.tree.leaves(ref), jax.tree.leaves(got)):
            np.testing.assert_array_equal(a, b, err_msg=rule)


def test_default_is_mean_and_repr():
    s = jpgpe.SysMPGPE(3, num_pairs=4)
    assert s.pair_rule == "mean" and "pair_rule" not in repr(s)
    assert "pair_rule='sum'" in repr(jpgpe.PGPE(3, num_pairs=4, pair_rule="sum"))
    default = run_updates(make("mean", pairs=4))
    implicit = run_updates(jpgpe.MixturePGPE(2, (-2.0, 2.0), num_components=3, num_pairs=4,
                                             lr_mu=0.05, lr_sigma=0.025, lr_pi=0.025))
    for a, b in zip(jax.tree.leaves(default), jax.tree.leaves(implicit)):
        np.testing.assert_array_equal(a, b)


def hand_state(s, mixture, baseline=0.5, best=2.0):
    state = s.init(jax.random.key(0))
    mixture = Mixture(*(jnp.asarray(a, jnp.float32) for a in mixture))
    return state._replace(mixture=mixture, baseline=jnp.float32(baseline),
                          best_reward=jnp.float32(best), num_updates=jnp.int32(3))


def hand_ask(mixture, eps, comps):
    comps = np.asarray(comps, np.int32)
    pick = lambda a: jnp.asarray(np.take_along_axis(np.asarray(a, np.float32), comps, 0))  # noqa
    return SymmetricAsk(jnp.asarray(eps, jnp.float32), jnp.asarray(comps),
                        Mixture(*(pick(a) for a in mixture)))


# n = 1, K = 2, P = 4 pairs all on component 1; pair 0 is lucky (r+ = 100, r- = 0), the
# other three are flat (r+ = r- = 1: f_mu = 0), so only pair 0 moves mu.
MIX = ([[0.5], [0.5]], [[-1.0], [1.0]], [[1.0], [1.0]])
EPS = [[0.8], [0.3], [-0.5], [1.2]]
REWARDS = jnp.array([100.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0])


@pytest.mark.parametrize("k", [1, 2])
def test_lucky_pair_pull(k):
    mix = MIX if k == 2 else tuple(a[1:] for a in MIX)
    comps = [[k - 1]] * 4
    alone = make("mean", k=k, pairs=1, n=1)  # the lucky pair by itself, same b and m
    one = alone.tell(hand_state(alone, mix), hand_ask(mix, EPS[:1], comps[:1]),
                     jnp.array([100.0, 0.0]))
    pull = float(one.mixture.means[k - 1, 0]) - 1.0
    assert pull == pytest.approx(0.05 * 0.8 * 100 / 100)  # α_μ f_mu ε, f_mu = 100/(200-100)
    for rule, share in (("mean", 1 / 4), ("sum", 1.0), ("sqrt", 1 / 2), ("sequential", 1.0)):
        s = make(rule, k=k, pairs=4, n=1)
        new = s.tell(hand_state(s, mix), hand_ask(mix, EPS, comps), REWARDS)
        step = float(new.mixture.means[k - 1, 0]) - 1.0
        assert step == pytest.approx(share * pull, rel=1e-5), rule
        if k == 2:
            assert float(new.mixture.means[0, 0]) == -1.0  # not chosen: unmoved


def test_sequential_is_one_pair_updates_in_turn():
    s, one = make("sequential", pairs=4, n=1, k=2), make("mean", pairs=1, n=1, k=2)
    comps = [[1], [0], [1], [1]]
    rewards = jnp.array([3.0, -1.0, 0.5, 2.0, 1.0, 0.2, 0.5, -2.0])
    start = hand_state(s, MIX)
    got = s.tell(start, hand_ask(MIX, EPS, comps), rewards)
    state = start
    for p in range(4):  # each pair from the state the previous one left
        ask = hand_ask(tuple(np.asarray(a) for a in state.mixture), EPS[p:p + 1], comps[p:p + 1])
        state = one.tell(state, ask, jnp.array([rewards[p], rewards[4 + p]]))
    for name in ("weights", "means", "stds"):
        np.testing.assert_allclose(getattr(got.mixture, name), getattr(state.mixture, name),
                                   rtol=1e-6, err_msg=name)
    assert float(got.baseline) == pytest.approx(float(state.baseline), rel=1e-6)
    assert float(got.best_reward) == float(state.best_reward) == 3.0
    assert int(got.num_updates) == 4  # one update, not four sub-steps
    flat = s.tell(start, hand_ask(MIX, EPS, comps), rewards.at[:].set(1.0))
    assert int(flat.num_updates) == 4 and math.isfinite(float(flat.baseline))


def test_bad_pair_rule_raises_eagerly():
    with pytest.raises(ValueError, match=r"pair_rule must be one of \['mean', 'sequential', "
                                         r"'sqrt', 'sum'\], got 'average'"):
        jpgpe.SysMPGPE(3, num_pairs=4, pair_rule="average")
    with pytest.raises(ValueError, match="applies to sampling='symmetric'"):
        jpgpe.MPGPE(3, num_samples=4, pair_rule="sum")
    assert jpgpe.MPGPE(3, num_samples=4, pair_rule="mean").pair_rule == "mean"


def test_study_keys_are_the_maps():
    """The many-pairs study's run r of (variant, algorithm) has the Fig. 7 map's key at
    every P and rule, so P = 1 repeats the map's runs."""
    from experiments.studies import fig7_map, fig7_map_run, many_pairs

    variants = fig7_map.select("pybrain")
    base = {g.slug: g for g in fig7_map_run.make_groups(
        variants, fig7_map.ALGORITHMS, fig7_map.strategy_of, 3, 0)}
    for pairs, rules in ((1, ["mean"]), (10, ["sum", "sequential"])):
        groups = many_pairs.groups_for(pairs, rules, variants, 3, 0)
        assert len(groups) == len(many_pairs.ALGORITHMS) * len(rules)
        for g in groups:
            algo, rule = g.slug.split(":")
            assert g.strategy.num_pairs == pairs and g.strategy.pair_rule == rule
            np.testing.assert_array_equal(jax.random.key_data(g.keys),
                                          jax.random.key_data(base[algo].keys))
