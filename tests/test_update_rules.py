"""One PGPE-family update against hand-computed numbers and an independent NumPy reference.

Every case runs in float64 with a negative σ/π factor and the paper's reward normalisation
(Sec. II-G, Eq. 16/17), for each value of the two switches that act on the factor: ``sigma_positive_only`` (σ moved only by samples with a positive factor) and
``min_factor`` (the floor of the factor: by default none, i.e. −∞, with symmetric sampling
and −1 with baseline sampling; the paper's −1; or a value in between). The
paths covered are the fused kernel (symmetric, K = 1 or one pair), the dense kernel
(symmetric with several pairs, or the dense twin of tests/dense.py) and baseline sampling (K = 1
and MPGPE's exact responsibilities). The reference below is written from
docs/ALGORITHMS.md ("One update"), loop by loop, without any of jpgpe's code.
"""
from __future__ import annotations

import math
import zlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from dense import dense as dense_twin
from jpgpe import normalization as norm
from jpgpe.distributions import Mixture
from jpgpe.updates import MIN_STD, MIN_WEIGHT
from jpgpe.strategies.baseline import BaselineAsk
from jpgpe.strategies.symmetric import SymmetricAsk

FLOORS = {"default": None, "paper": -1.0, "none": -math.inf, "half": -0.5}  # default: −∞
# with symmetric sampling, −1 with baseline sampling


def x64():
    return jax.enable_x64(True)


# ------------------------------------------------------------------ the reference

def reference_update(w, mu, sd, draws, comps, r, *, symmetric, exact, baseline, best_prev,
                     first, lr, positive_only=True, min_factor=-1.0, max_reward=None,
                     decay=0.9):
    """One update by the rules of docs/ALGORITHMS.md, in plain NumPy loops.

    ``draws`` are the perturbations ε (symmetric, ``(P, n)``) or the samples θ (baseline,
    ``(S, n)``); ``comps`` the chosen components. Returns ``(w, mu, sd, baseline, best)``.
    """
    w, mu, sd = (np.array(a, np.float64) for a in (w, mu, sd))
    r = np.asarray(r, np.float64)
    K, n = mu.shape
    b = r.mean() if first else baseline
    best = max(best_prev, r.max())
    m = best if max_reward is None else max_reward

    def ratio(num, den):
        return num / den if den > 0 else 0.0

    g_mu, g_sd, g_w = np.zeros((K, n)), np.zeros((K, n)), np.zeros((K, n))
    if symmetric:
        P = len(r) // 2
        for p in range(P):
            rp, rm = r[p], r[P + p]
            f_mu = ratio(rp - rm, 2 * m - rp - rm)  # Eq. 16
            f = max(ratio((rp + rm) / 2 - b, m - b), min_factor)
            f_sd = max(f, 0.0) if positive_only else f
            for i in range(n):
                k, e = comps[p, i], draws[p, i]
                g_mu[k, i] += f_mu * e / P
                g_sd[k, i] += f_sd * (e * e - sd[k, i] ** 2) / sd[k, i] / P
                g_w[k, i] += f / P
    else:
        S = len(r)
        for s in range(S):
            f = max(ratio(r[s] - b, m - b), min_factor)  # Eq. 17
            f_sd = max(f, 0.0) if positive_only else f
            for i in range(n):
                theta = draws[s, i]
                if exact:
                    dens = np.array([w[k, i] * math.exp(-0.5 * ((theta - mu[k, i]) / sd[k, i]) ** 2)
                                     / sd[k, i] for k in range(K)])
                    resp = dens / dens.sum()
                else:
                    resp = np.eye(K)[comps[s, i]]
                for k in range(K):
                    d = theta - mu[k, i]
                    g_mu[k, i] += f * resp[k] * d / S
                    g_sd[k, i] += f_sd * resp[k] * (d * d - sd[k, i] ** 2) / sd[k, i] / S
                    g_w[k, i] += f * resp[k] / S
    new = []
    for old, g, a in ((mu, g_mu, lr["mu"]), (sd, g_sd, lr["sigma"]), (w, g_w, lr["pi"])):
        stepped = old + a * g
        new.append(np.where(np.isfinite(stepped), stepped, old))
    mu2, sd2, w2 = new
    sd2 = np.maximum(sd2, MIN_STD)
    w2 = np.maximum(w2, MIN_WEIGHT)
    w2 = w2 / w2.sum(0)
    return w2, mu2, sd2, decay * b + (1 - decay) * r.mean(), best


# ------------------------------------------------------------------ helpers

def state_with(s, mixture, *, baseline, best, num_updates, min_factor=None):
    """``s``'s fresh float64 state with the given mixture and statistics."""
    state = s.init(jax.random.key(0))
    hp = state.hyperparams
    if min_factor is not None:
        hp = hp._replace(min_factor=jnp.asarray(min_factor, jnp.float64))
    mixture = Mixture(*(jnp.asarray(a, jnp.float64) for a in mixture))
    return state._replace(mixture=mixture, baseline=jnp.asarray(baseline, jnp.float64),
                          best_reward=jnp.asarray(best, jnp.float64),
                          num_updates=jnp.asarray(num_updates, jnp.int32), hyperparams=hp)


def symmetric_ask(mixture, eps, comps):
    """A hand-made SymmetricAsk for perturbations ``eps`` about components ``comps``."""
    eps, comps = np.asarray(eps, np.float64), np.asarray(comps, np.int32)
    pick = lambda a: jnp.asarray(np.take_along_axis(np.asarray(a), comps, axis=0))  # noqa: E731
    return SymmetricAsk(jnp.asarray(eps), jnp.asarray(comps), Mixture(*(pick(a) for a in mixture)))


def floor_value(strategy_default, name):
    return strategy_default if FLOORS[name] is None else FLOORS[name]


# ------------------------------------------------------------------ hand-computed cases
#
# PGPE, n = 2, one pair: μ = (0.5, −1), σ = (1, 2), ε = (0.5, 3), b = 2, best seen 4,
# r⁺ = −3, r⁻ = −5, so m = 4, f_μ = 2/16 = 0.125 and f = (−4 − 2)/(4 − 2) = −3.
# (ε² − σ²)/σ = (−0.75, 2.5); α_μ = α_σ = 0.2.
#   μ' = μ + 0.2 · 0.125 · ε = (0.5125, −0.925) in every case;
#   σ' = σ − 0.2 · f_used · (−0.75, 2.5)   (f_used = 0 when sigma_positive_only):
PGPE_SIGMA = {
    **{(True, name): [1.0, 2.0] for name in FLOORS},
    (False, "paper"): [1.15, 1.5],      # f floored at −1
    (False, "default"): [1.45, 0.5],    # f = −3 (symmetric sampling: no floor)
    (False, "none"): [1.45, 0.5],
    (False, "half"): [1.075, 1.75],     # f floored at −0.5
}


@pytest.mark.parametrize("positive_only", [True, False])
@pytest.mark.parametrize("dense", [False, True])
def test_pgpe_symmetric_update_by_hand(positive_only, dense):
    with x64():
        s = jpgpe.PGPE(2, (-1.0, 1.0), sigma_positive_only=positive_only)
        s = dense_twin(s) if dense else s
        assert s.fused is not dense
        mix = ([[1.0, 1.0]], [[0.5, -1.0]], [[1.0, 2.0]])
        ask = symmetric_ask(mix, [[0.5, 3.0]], [[0, 0]])
        tell = jax.jit(s.tell)
        for name in FLOORS:
            state = state_with(s, mix, baseline=2.0, best=4.0, num_updates=5,
                               min_factor=FLOORS[name])
            new = tell(state, ask, jnp.array([-3.0, -5.0]))
            np.testing.assert_allclose(new.mixture.means, [[0.5125, -0.925]], rtol=1e-14)
            np.testing.assert_allclose(new.mixture.stds, [PGPE_SIGMA[positive_only, name]],
                                       rtol=1e-14, err_msg=name)
            np.testing.assert_array_equal(new.mixture.weights, [[1.0, 1.0]])
            assert float(new.baseline) == pytest.approx(0.9 * 2.0 + 0.1 * -4.0, rel=1e-14)
            assert float(new.best_reward) == 4.0 and int(new.num_updates) == 6


# SyS-MPGPE, n = 1, K = 2, one pair choosing component 1: π = (0.5, 0.5), μ = (−1, 1),
# σ = (1, 1), ε = 0.5, same rewards and statistics (f = −3, f_μ = 0.125), α_π = 0.1.
#   μ₁' = 1 + 0.2 · 0.125 · 0.5 = 1.0125;  σ₁' = 1 + 0.2 · f_used · 0.75;
#   π₁ = 0.5 + 0.1 · f_floored, then both renormalised; component 0 keeps μ and σ.
SYS_SIGMA = {(True, n): 1.0 for n in FLOORS} | {
    (False, "paper"): 1.15, (False, "default"): 1.45, (False, "none"): 1.45, (False, "half"): 1.075}
SYS_PI1 = {"paper": 0.4, "default": 0.2, "none": 0.2, "half": 0.45}   # before renormalisation


@pytest.mark.parametrize("positive_only", [True, False])
@pytest.mark.parametrize("num_pairs", [1, 2])
def test_sys_mpgpe_update_by_hand(positive_only, num_pairs):
    """One pair takes the fused kernel; two identical pairs (the dense kernel, averaged over
    pairs) must give the same step."""
    with x64():
        s = jpgpe.SysMPGPE(1, (-1.0, 1.0), num_components=2, num_pairs=num_pairs,
                           sigma_positive_only=positive_only)
        assert s.fused is (num_pairs == 1)
        mix = ([[0.5], [0.5]], [[-1.0], [1.0]], [[1.0], [1.0]])
        ask = symmetric_ask(mix, [[0.5]] * num_pairs, [[1]] * num_pairs)
        rewards = jnp.array([-3.0] * num_pairs + [-5.0] * num_pairs)
        tell = jax.jit(s.tell)
        for name in FLOORS:
            state = state_with(s, mix, baseline=2.0, best=4.0, num_updates=5,
                               min_factor=FLOORS[name])
            new = tell(state, ask, rewards)
            np.testing.assert_allclose(new.mixture.means, [[-1.0], [1.0125]], rtol=1e-14)
            np.testing.assert_allclose(new.mixture.stds, [[1.0], [SYS_SIGMA[positive_only, name]]],
                                       rtol=1e-14, err_msg=name)
            pi1 = SYS_PI1[name]
            np.testing.assert_allclose(new.mixture.weights, [[0.5 / (0.5 + pi1)], [pi1 / (0.5 + pi1)]],
                                       rtol=1e-14, err_msg=name)


# MPGPE, n = 1, K = 2, one sample θ = 0 half-way between μ = (−1, 1) with σ = (2, 2) and
# π = (0.5, 0.5), so l = (0.5, 0.5). r = −4, b = 2, best seen 4: f = (−4 − 2)/(4 − 2) = −3.
# Baseline sampling floors the one factor f, which the μ step uses as well:
#   μ' = μ + 0.2 · f_floored · 0.5 · (θ − μ) = μ + 0.1 · f_floored · (1, −1);
#   σ' = 2 + 0.2 · f_used · 0.5 · ((θ − μ)² − σ²)/σ = 2 − 0.15 · f_used.
MPGPE_MU1 = {"paper": 1.1, "default": 1.1, "none": 1.3, "half": 1.05}  # default: −1 (baseline)
MPGPE_SIGMA = {(True, n): 2.0 for n in FLOORS} | {
    (False, "paper"): 2.15, (False, "default"): 2.15, (False, "none"): 2.45, (False, "half"): 2.075}


@pytest.mark.parametrize("positive_only", [True, False])
def test_mpgpe_update_by_hand(positive_only):
    with x64():
        s = jpgpe.MPGPE(1, (-1.0, 1.0), num_components=2, sigma_positive_only=positive_only)
        mix = ([[0.5], [0.5]], [[-1.0], [1.0]], [[2.0], [2.0]])
        ask = BaselineAsk(jnp.zeros((1, 1)))
        tell = jax.jit(s.tell)
        for name in FLOORS:
            state = state_with(s, mix, baseline=2.0, best=4.0, num_updates=5,
                               min_factor=FLOORS[name])
            new = tell(state, ask, jnp.array([-4.0]))
            mu1 = MPGPE_MU1[name]
            np.testing.assert_allclose(new.mixture.means, [[-mu1], [mu1]], rtol=1e-14, err_msg=name)
            sd = MPGPE_SIGMA[positive_only, name]
            np.testing.assert_allclose(new.mixture.stds, [[sd], [sd]], rtol=1e-14, err_msg=name)
            np.testing.assert_allclose(new.mixture.weights, [[0.5], [0.5]], rtol=1e-14)


def test_first_update_moves_only_the_means():
    """No baseline yet: b is the batch mean, so f = 0 and only the μ step is taken."""
    with x64():
        s = jpgpe.SysMPGPE(1, (-1.0, 1.0), num_components=2, sigma_positive_only=False)
        mix = ([[0.5], [0.5]], [[-1.0], [1.0]], [[1.0], [1.0]])
        state = state_with(s, mix, baseline=123.0, best=-np.inf, num_updates=0)
        new = jax.jit(s.tell)(state, symmetric_ask(mix, [[0.5]], [[1]]), jnp.array([3.0, 1.0]))
        # m = 3 (this batch), f_μ = 2/(6 − 4) = 1: μ₁' = 1 + 0.2 · 0.5
        np.testing.assert_allclose(new.mixture.means, [[-1.0], [1.1]], rtol=1e-14)
        np.testing.assert_allclose(new.mixture.stds, [[1.0], [1.0]], rtol=1e-14)
        np.testing.assert_allclose(new.mixture.weights, [[0.5], [0.5]], rtol=1e-14)
        assert float(new.baseline) == pytest.approx(2.0, rel=1e-14)  # 0.9 · 2 + 0.1 · 2
        assert float(new.best_reward) == 3.0


# ------------------------------------------------------------------ random cases vs the reference

RATES = dict(lr_mu=0.3, lr_sigma=0.25, lr_pi=0.2)
CASES = {  # name -> (strategy class, constructor kwargs, symmetric, exact responsibilities)
    "PGPE fused": (jpgpe.PGPE, dict(num_pairs=3), True, False),
    "PGPE dense": (lambda *a, **kw: dense_twin(jpgpe.PGPE(*a, **kw)), dict(num_pairs=3), True, False),
    "SysMPGPE fused": (jpgpe.SysMPGPE, dict(num_components=3, num_pairs=1), True, False),
    "SysMPGPE dense": (jpgpe.SysMPGPE, dict(num_components=3, num_pairs=4), True, False),
    "PGPE baseline": (jpgpe.PGPE, dict(sampling="baseline", num_samples=3), False, True),
    "MPGPE": (jpgpe.MPGPE, dict(num_components=3, num_samples=3), False, True),
}
SWITCHES = [(True, None), (False, None), (True, 0.5), (False, 0.5)]  # (sigma_positive_only,
# max_reward)


def build(case, **kwargs):
    """The case's strategy on n = 4 parameters (PGPE's α_π is fixed: π stays 1)."""
    cls, options, _, _ = CASES[case]
    rates = {k: v for k, v in RATES.items() if not (case.startswith("PGPE") and k == "lr_pi")}
    return cls(4, (-2.0, 2.0), **rates, **options, **kwargs)


@pytest.mark.parametrize("switches", SWITCHES, ids=lambda v: "spo%d-max%s" % v)
@pytest.mark.parametrize("case", sorted(CASES))
def test_update_equals_the_reference(case, switches):
    _, _, symmetric, exact = CASES[case]
    positive_only, max_reward = switches
    with x64():
        s = build(case, sigma_positive_only=positive_only, max_reward=max_reward)
        K, n = s.num_components, s.num_params
        rng = np.random.default_rng(zlib.crc32(repr((case, switches)).encode()))
        w = rng.uniform(0.1, 1.0, (K, n))
        mix = (w / w.sum(0), rng.normal(0.0, 1.0, (K, n)), rng.uniform(0.3, 1.5, (K, n)))
        ask_fn, tell = jax.jit(s.ask), jax.jit(s.tell)
        default_floor = -math.inf if symmetric else -1.0
        rows = s.num_pairs if symmetric else s.num_samples
        for trial, name in enumerate(FLOORS):
            state = state_with(s, mix, baseline=-1.0, best=0.3, num_updates=7,
                               min_factor=FLOORS[name])
            pop, ask = ask_fn(jax.random.key(trial), state)
            # m = 0.3 (or the known 0.5) and b = -1: a reward of -5 gives a factor below -1
            # (-2.6 or -8/3), -1.3 one in (-1, 0) (-0.23 or -0.2)
            r = rng.uniform(-6.0, 0.2, s.population_size)
            r[0] = (-5.0, -1.3, -5.0, -5.0)[trial]
            r[min(1, rows - 1)] = (-1.3, -5.0, -1.3, -1.3)[trial] if rows > 1 else r[0]
            if symmetric:
                k = min(2, rows)
                r[rows:rows + k] = r[:k]  # the first pairs' mean is that value
            new = tell(state, ask, jnp.asarray(r))
            draws, comps = ((ask.perturbations, ask.components) if symmetric
                            else (ask.samples, np.zeros(ask.samples.shape, np.int32)))
            want = reference_update(
                *mix, np.asarray(draws), np.asarray(comps), r, symmetric=symmetric,
                exact=exact, baseline=-1.0, best_prev=0.3, first=False,
                lr=dict(mu=s.lr_mu, sigma=s.lr_sigma, pi=s.lr_pi),
                positive_only=positive_only, min_factor=floor_value(default_floor, name),
                max_reward=max_reward)
            got = (new.mixture.weights, new.mixture.means, new.mixture.stds, new.baseline,
                   new.best_reward)
            for label, a, b in zip(("weights", "means", "stds", "baseline", "best"), got, want):
                np.testing.assert_allclose(np.asarray(a), b, rtol=1e-11, atol=1e-13,
                                           err_msg=f"{case} {name} {label}")
            assert int(new.num_updates) == 8


# ------------------------------------------------------------------ the pieces of one update

def test_normalisation_factors_by_hand():
    with x64():
        rp, rm = jnp.array([3.0, 4.0, 1.0]), jnp.array([1.0, 4.0, -3.0])
        # (r⁺ − r⁻)/(2m − r⁺ − r⁻) and ((r⁺ + r⁻)/2 − b)/(m − b) (Eq. 16), floored at −1
        f_mu, f = norm.symmetric_factors(rp, rm, 2.0, 4.0, -1.0)
        np.testing.assert_allclose(f_mu, [2 / 4, 0.0, 4 / 10], rtol=1e-14)  # 0/0 -> 0
        np.testing.assert_allclose(f, [0.0, 1.0, -1.0], rtol=1e-14)  # −3/2 floored
        # no floor: the same f_μ, and f = −3/2 kept
        f_mu, f = norm.symmetric_factors(rp, rm, 2.0, 4.0, -np.inf)
        np.testing.assert_allclose(f_mu, [2 / 4, 0.0, 4 / 10], rtol=1e-14)
        np.testing.assert_allclose(f, [0.0, 1.0, -1.5], rtol=1e-14)
        # m = b: the spread factor has a zero denominator, hence 0
        _, f = norm.symmetric_factors(rp, rm, 4.0, 4.0, -1.0)
        np.testing.assert_array_equal(f, [0.0, 0.0, 0.0])
        # r⁺ = r⁻ = m: the μ factor's denominator is 0, hence 0
        f_mu, _ = norm.symmetric_factors(jnp.array([4.0]), jnp.array([4.0]), 2.0, 4.0, -1.0)
        np.testing.assert_array_equal(f_mu, [0.0])
        # (r − b)/(m − b) (Eq. 17), floored at −1, −2.5 or not at all
        r = jnp.array([5.0, 2.0, -10.0, 3.0])
        np.testing.assert_allclose(norm.baseline_factor(r, 2.0, 5.0, -1.0),
                                   [1.0, 0.0, -1.0, 1 / 3], rtol=1e-14)
        np.testing.assert_allclose(norm.baseline_factor(r, 2.0, 5.0, -2.5),
                                   [1.0, 0.0, -2.5, 1 / 3], rtol=1e-14)
        np.testing.assert_allclose(norm.baseline_factor(r, 2.0, 5.0, -np.inf),
                                   [1.0, 0.0, -4.0, 1 / 3], rtol=1e-14)
        np.testing.assert_array_equal(norm.baseline_factor(r, 5.0, 5.0, -1.0), 0.0)
        np.testing.assert_array_equal(norm.baseline_factor(r, 6.0, 5.0, -1.0), 0.0)


def test_safe_ratio_reference_maximum_and_moving_average():
    with x64():
        np.testing.assert_array_equal(
            norm.safe_ratio(jnp.array([1.0, 1.0, -2.0, 3.0]), jnp.array([2.0, 0.0, -1.0, 1e-300])),
            [0.5, 0.0, 0.0, 3e300])
        assert float(norm.reference_maximum(jnp.nan, 7.0)) == 7.0
        assert float(norm.reference_maximum(2.0, 7.0)) == 2.0
        assert float(norm.moving_average(10.0, 0.0, 0.9)) == pytest.approx(9.0, rel=1e-15)
        assert float(norm.moving_average(10.0, 20.0, 0.25)) == pytest.approx(17.5, rel=1e-15)
        clean, ok, _, _ = norm.clean_batch(jnp.array([3.0, jnp.nan, -1.0, jnp.inf, -jnp.inf]))
        np.testing.assert_array_equal(clean, [3.0, -1.0, -1.0, -1.0, -1.0])
        assert bool(ok)
        clean, ok, _, _ = norm.clean_batch(jnp.array([jnp.nan, jnp.inf]))
        assert not bool(ok) and np.all(np.isfinite(np.asarray(clean)))


@pytest.mark.parametrize("raw", [
    [3.0, 1.5], [3.0, jnp.nan], [jnp.inf, -2.0], [jnp.nan, jnp.inf],
    [3.0, jnp.nan, -1.0, jnp.inf, -jnp.inf, 0.25], [-0.5, -0.5, -0.5], [7.0]])
def test_a_batch_s_statistics_are_those_of_its_cleaned_rewards(raw):
    """clean_batch's largest and mean reward are those of the cleaned rewards (each
    non-finite one replaced by the smallest finite one, all 0 if none is finite), exactly
    where every reward is finite and for pairs, within rounding otherwise."""
    with x64():
        b = norm.clean_batch(jnp.array(raw))
        finite = np.isfinite(raw)
        fill = np.min(np.asarray(raw)[finite]) if finite.any() else 0.0
        clean = np.where(finite, raw, fill)
        np.testing.assert_array_equal(b.rewards, clean)
        assert bool(b.any_finite) == bool(finite.any())
        assert float(b.max) == clean.max()
        exact = finite.all() or len(raw) <= 2
        assert float(b.mean) == pytest.approx(clean.mean(), rel=0 if exact else 1e-15)


def test_a_batch_s_reductions_read_only_the_raw_rewards():
    """Every reduction of clean_batch reads the rewards through elementwise operations
    only, never another reduction's result: on a GPU XLA then computes all of them in one
    kernel (reducing the cleaned rewards again was a second kernel per update)."""
    from jax.extend.core import Literal

    jaxpr = jax.make_jaxpr(norm.clean_batch)(jnp.ones(4)).jaxpr
    reduced = set()  # variables that depend on a reduction's result
    for eqn in jaxpr.eqns:
        inputs = {v for v in eqn.invars if not isinstance(v, Literal)}
        if eqn.primitive.name.startswith(("reduce_", "argm")):
            assert not inputs & reduced, f"{eqn.primitive.name} reads a reduction's result"
            reduced.update(eqn.outvars)
        elif inputs & reduced:
            reduced.update(eqn.outvars)
    assert len([e for e in jaxpr.eqns if e.primitive.name.startswith("reduce_")]) >= 4


@pytest.mark.parametrize("dense", [False, True])
def test_floors_and_overflow_in_the_step(dense):
    """σ and π floors (updates.MIN_STD, MIN_WEIGHT), renormalised π, and an overflowing
    entry keeping its old value, on the fused and the dense kernel."""
    with x64():
        s = jpgpe.SysMPGPE(2, (-1.0, 1.0), num_components=2, sigma_positive_only=False,
                           lr_pi=1.0, lr_sigma=1.0)
        s = dense_twin(s) if dense else s
        assert s.fused is not dense
        mix = ([[0.5, 0.5], [0.5, 0.5]], [[0.0, 0.0], [1.0, 1.0]], [[1.0, 1.0], [1.0, 1.0]])
        # the pair chooses component 0 of both parameters; ε² of the second overflows
        ask = symmetric_ask(mix, [[3.0, 1e200]], [[0, 0]])
        state = state_with(s, mix, baseline=2.0, best=4.0, num_updates=5, min_factor=-np.inf)
        new = jax.jit(s.tell)(state, ask, jnp.array([-3.0, -5.0]))  # f_μ = 0.125, f = -3
        mu, sd, w = (np.asarray(a) for a in (new.mixture.means, new.mixture.stds, new.mixture.weights))
        np.testing.assert_allclose(mu[0], [0.2 * 0.125 * 3.0, 0.2 * 0.125 * 1e200], rtol=1e-14)
        np.testing.assert_array_equal(mu[1], [1.0, 1.0])
        # σ₀₀ = 1 + (-3)(9 - 1)/1 = -23, floored at MIN_STD; σ₀₁'s step is -inf: σ₀₁ stays 1
        np.testing.assert_array_equal(sd, [[MIN_STD, 1.0], [1.0, 1.0]])
        # π₀ = 0.5 + 1 · (-3) < 0, floored at MIN_WEIGHT; the columns renormalised
        total = MIN_WEIGHT + 0.5
        np.testing.assert_allclose(w, [[MIN_WEIGHT / total] * 2, [0.5 / total] * 2], rtol=1e-14)


@pytest.mark.parametrize("num_pairs", [1, 2, 3])
def test_pairs_are_averaged_into_the_components_they_chose(num_pairs):
    """The dense estimator's per-component gradient is Σ_p ĝ_p / P over the pairs that
    chose the component (each parameter separately), whatever the number of pairs (one
    pair takes a shortcut that must give the same)."""
    s = jpgpe.SysMPGPE(5, (-1.0, 1.0), num_components=3, num_pairs=num_pairs)
    rng = np.random.default_rng(num_pairs)
    chosen = rng.integers(0, 3, size=(num_pairs, 5))
    mask = chosen[:, None, :] == np.arange(3)[None, :, None]  # (P, K, n)
    per_pair = {k: rng.normal(size=(num_pairs, 5)).astype(np.float32)
                for k in ("means", "stds", "weights")}
    got = s._average_into_components(jnp.asarray(mask), {k: jnp.asarray(v)
                                                         for k, v in per_pair.items()})
    for k, v in per_pair.items():
        want = np.where(mask, v[:, None, :], 0.0).sum(0) / num_pairs
        np.testing.assert_allclose(np.asarray(got[k]), want, rtol=1e-6, atol=1e-7)
