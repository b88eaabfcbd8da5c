"""The Rastrigin function on the box [-5.12, 5.12]^n, batched, with its known optima.

    Ras(x) = 10 n + sum_i (x_i^2 - 10 cos(2 pi x_i)),   every x_i clipped to [-5.12, 5.12]

(Sec. III-A of the paper). The minimum is 0 at the origin. Per coordinate the maximum over
the box is at |x_i| = ARGMAX_1D ~ 4.52299366, close to but not at the bound, with value
MAX_1D ~ 40.35329019; the n-D maximum is n * MAX_1D, attained at the 2^n sign patterns.
Clipping (rather than penalising) follows the paper: a sample outside the box scores what
its projection onto the box scores.

jpgpe maximises reward; to minimise Rastrigin call ``jpgpe.optimize(..., maximize=False)``.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

BOUND = 5.12
"""Half-width of the search box: every coordinate is clipped to [-BOUND, BOUND]."""

ARGMAX_1D = 4.522993659584519
"""|x| maximising x^2 - 10 cos(2 pi x) + 10 on [-5.12, 5.12] (Newton on the derivative)."""

MAX_1D = 40.35329019383896
"""Per-coordinate maximum value of the Rastrigin function on the box."""

MIN_VALUE = 0.0
"""Global minimum (at the origin), any n."""

REACH_FRACTION = 0.999
"""A run *reached the global optimum* when its quality (see :func:`fraction_of_optimum`)
is at least this: within 0.1 % of the value range [0, n * MAX_1D] from the best value."""


# Taylor coefficients of cos(u) = 1 + c1 u² + c2 u⁴ + ..., |u| <= π/2: truncation error
# below 1e-10 with seven terms (float32 rounds at 6e-8) and below 1e-17 with ten (float64).
_COS_TERMS = tuple((-1.0) ** k / math.factorial(2 * k) for k in range(1, 11))


def cos_2pi(x: jnp.ndarray) -> jnp.ndarray:
    """cos(2πx), elementwise, by exact range reduction and a polynomial.

    With t = x − round(x) in [−1/2, 1/2] and r = min(|t|, 1/2 − |t|) in [0, 1/4] (both
    exact in floating point), cos(2πx) = ±cos(2πr), + where |t| <= 1/4, and cos of
    |2πr| <= π/2 is a short even polynomial. The result is exactly ±1 at the integers and
    half-integers (so Rastrigin is exactly 0 at its minimum) and within a few units in the
    last place elsewhere: more accurate than ``jnp.cos(2 * jnp.pi * x)`` in float32, whose
    argument loses |2πx|·2⁻²⁴ before the cosine sees it. It also vectorises on CPUs,
    where XLA's ``cos`` does not. ``jax.grad`` gives −2π sin(2πx).
    """
    x = jnp.asarray(x)
    terms = _COS_TERMS if x.dtype == jnp.float64 else _COS_TERMS[:7]
    a = jnp.abs(x - jnp.round(x))
    u = (2.0 * math.pi) * jnp.minimum(a, 0.5 - a)
    u2 = u * u
    poly = jnp.zeros_like(u)
    for c in reversed(terms):  # Horner, innermost (highest) term first
        poly = u2 * (c + poly)
    return jnp.where(a <= 0.25, 1.0, -1.0) * (1.0 + poly)


def rastrigin(x: jnp.ndarray) -> jnp.ndarray:
    """Rastrigin value of each row: ``(..., n) -> (...)``, coordinates clipped to the box.

    Args:
      x: points, the last axis holding the n coordinates (e.g. a population ``(P, n)``).
    Returns:
      The values, one per point, in x's floating dtype.
    """
    return _rastrigin(x, cos_2pi)


def rastrigin_reference(x: jnp.ndarray) -> jnp.ndarray:
    """:func:`rastrigin` written with ``jnp.cos(2πx)``: the textbook form, kept to test the
    fast one against and for benchmarks that compare with other libraries' Rastrigin."""
    return _rastrigin(x, lambda x: jnp.cos(2.0 * jnp.pi * x))


def _rastrigin(x, cos_of_2pi):
    x = jnp.clip(jnp.asarray(x), -BOUND, BOUND)
    return 10.0 * x.shape[-1] + jnp.sum(x * x - 10.0 * cos_of_2pi(x), axis=-1)


def rastrigin_max(n: int) -> float:
    """The global maximum of the n-D Rastrigin function on the box: ``n * MAX_1D``."""
    return float(n) * MAX_1D


def rastrigin_argmax(n: int, signs=None) -> jnp.ndarray:
    """One of the 2^n maximisers (all coordinates +ARGMAX_1D unless ``signs`` is given)."""
    base = jnp.full((n,), ARGMAX_1D)
    return base if signs is None else base * jnp.sign(jnp.asarray(signs))


def fraction_of_optimum(value, n: int, maximize: bool = True):
    """Quality in [0, 1]: how far ``value`` is from the worst to the best value of the box.

    Maximising: ``value / (n * MAX_1D)``; minimising: ``1 - value / (n * MAX_1D)``. Both are 1
    at the goal's optimum and 0 at the opposite one. Works on numbers and arrays.
    """
    q = value / rastrigin_max(n)
    return q if maximize else 1.0 - q


def reach_threshold(n: int, maximize: bool = True, fraction: float = REACH_FRACTION) -> float:
    """The function value a run must reach (>= when maximising, <= when minimising)."""
    top = rastrigin_max(n)
    return fraction * top if maximize else (1.0 - fraction) * top
