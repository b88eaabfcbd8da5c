"""Independent mixtures of Gaussians over a parameter vector (paper Sec. II-B, II-C).

Every parameter θ_i has its own mixture of K Gaussians with weights π_ik, means μ_ik and
standard deviations σ_ik (Eq. 10). K = 1 is plain PGPE's diagonal Gaussian (Eq. 9).
A :class:`Mixture` is a pytree of three ``(K, num_params)`` arrays, so it can be
``jit``-ed, ``vmap``-ed, scanned over and checkpointed without special code. Components
lie along the leading axis so that every reduction over components is a sum of rows,
vectorised over parameters.

All functions are pure. Shapes: ``n`` parameters, ``K`` components, ``S`` samples.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import platforms

Array = jax.Array

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


class Mixture(NamedTuple):
    """Mixture of K Gaussians for each of n parameters.

    Attributes:
      weights: ``(K, n)`` mixing coefficients π_ik; every column lies on the simplex.
      means: ``(K, n)`` component means μ_ik.
      stds: ``(K, n)`` component standard deviations σ_ik > 0.
    """

    weights: Array
    means: Array
    stds: Array

    @property
    def num_params(self) -> int:
        return self.means.shape[-1]

    @property
    def num_components(self) -> int:
        return self.means.shape[-2]


def uniform_mixture(
    key: Array,
    num_params: int,
    num_components: int,
    low: float,
    high: float,
    init_std: float | None = None,
    dtype=None,
) -> Mixture:
    """A mixture that is (near) uniform over ``[low, high]`` for every parameter.

    The interval is cut into K equal cells of width d. For K > 1 each component sits at a
    cell center with σ = d/√2: the sum of equally weighted Gaussians spaced d apart with
    that width is flat to about 1e-4 relative ripple inside the interval. For K = 1 (plain
    PGPE) the single mean is drawn uniformly from the interval (a mean at the center of a
    symmetric task such as Rastrigin would never move under symmetric sampling) and σ is
    the standard deviation of the uniform distribution, d/√12.

    Args:
      key: PRNG key (used only for K = 1).
      num_params, num_components: n and K.
      low, high: the search interval.
      init_std: overrides the default σ of every component.
      dtype: float dtype (default: JAX's default float).

    Returns:
      A :class:`Mixture` with ``(K, n)`` leaves and π = 1/K.
    """
    dtype = dtype or jnp.result_type(float)
    width = (high - low) / num_components
    if num_components == 1:
        means = jax.random.uniform(key, (1, num_params), dtype, low, high)
        std = width / math.sqrt(12.0)
    else:
        centers = low + width * (jnp.arange(num_components, dtype=dtype) + 0.5)
        means = jnp.broadcast_to(centers[:, None], (num_components, num_params))
        std = width / math.sqrt(2.0)
    if init_std is not None:
        std = init_std
    stds = jnp.full((num_components, num_params), std, dtype)
    weights = jnp.full((num_components, num_params), 1.0 / num_components, dtype)
    return Mixture(weights, means.astype(dtype), stds)


def component_log_densities(mixture: Mixture, theta: Array) -> Array:
    """log N(θ_i | μ_ik, σ_ik²) for every parameter and component: ``(..., n) -> (..., K, n)``."""
    z = (theta[..., None, :] - mixture.means) / mixture.stds
    return -0.5 * z**2 - jnp.log(mixture.stds) - _LOG_SQRT_2PI


def log_prob(mixture: Mixture, theta: Array) -> Array:
    """log p(θ | ρ) = Σ_i log Σ_k π_ik N(θ_i | μ_ik, σ_ik²) (Eq. 10): ``(..., n) -> (...)``."""
    per_param = jax.nn.logsumexp(
        component_log_densities(mixture, theta), axis=-2, b=mixture.weights
    )
    return per_param.sum(axis=-1)


def responsibilities(mixture: Mixture, theta: Array) -> Array:
    """l_ik = π_ik N(θ_i | μ_ik, σ_ik²) / p(θ_i) (Eq. 11): ``(..., n) -> (..., K, n)``."""
    logits = jnp.log(mixture.weights) + component_log_densities(mixture, theta)
    return jax.nn.softmax(logits, axis=-2)


def log_prob_grads(mixture: Mixture, theta: Array) -> Mixture:
    """Closed-form ∂ log p(θ|ρ) / ∂ρ for one sample θ of shape ``(n,)`` (Eq. 9, 11).

    With l_ik the responsibilities:
      ∂/∂μ_ik = l_ik (θ_i − μ_ik) / σ_ik²,
      ∂/∂σ_ik = l_ik ((θ_i − μ_ik)² − σ_ik²) / σ_ik³,
      ∂/∂π_ik = N(θ_i | μ_ik, σ_ik²) / p(θ_i) = l_ik / π_ik   (π treated as free, unconstrained).
    The paper writes ∇_π log p = l_ik, which is π_ik times the exact derivative above; the
    update rules (Eq. 12, 17) use that l_ik form (a step scaled by π, like the σ² scaling of
    the μ step). For K = 1 these reduce to Eq. 9.

    Returns:
      A :class:`Mixture` of ``(K, n)`` derivatives (weights, means, stds fields).
    """
    resp = responsibilities(mixture, theta)
    diff = theta[..., None, :] - mixture.means
    var = mixture.stds**2
    return Mixture(
        weights=resp / mixture.weights,
        means=resp * diff / var,
        stds=resp * (diff**2 - var) / (var * mixture.stds),
    )


def _components_from_uniform(mixture: Mixture, u: Array) -> Array:
    """Inverse-CDF component choice from uniforms ``u`` in [0, 1): ``(S, n) -> (S, n)`` ints."""
    cdf = jnp.cumsum(mixture.weights, axis=-2)
    return (u[..., None, :] * cdf[-1] >= cdf).sum(axis=-2).clip(max=mixture.num_components - 1)


def _uniforms_and_normals(key: Array, shape, dtype) -> tuple[Array, Array]:
    """Uniforms in [0, 1) and standard normals from one random-bits call (both ``shape``)."""
    v = jax.random.uniform(key, (2, *shape), dtype, minval=jnp.nextafter(-1.0, 0.0).astype(dtype), maxval=1.0)
    return 0.5 * (v[0] + 1.0), math.sqrt(2.0) * jax.scipy.special.erfinv(v[1])


def choose_components(key: Array, mixture: Mixture, num_draws: int) -> Array:
    """Pick a component k for every parameter with probability π_ik: ``(num_draws, n)`` ints.

    Inverse-CDF sampling: one uniform number per draw and parameter, compared with the
    cumulative weights (K + 1 times fewer random numbers than Gumbel-max sampling).
    """
    u = jax.random.uniform(key, (num_draws, mixture.num_params), mixture.weights.dtype)
    return _components_from_uniform(mixture, u)


def component_mask(components: Array, num_components: int) -> Array:
    """One-hot mask of the chosen components: ``(S, n) -> (S, K, n)`` booleans."""
    return components[..., None, :] == jnp.arange(num_components)[:, None]


def _gather(values: Array, components: Array) -> Array:
    return jnp.take_along_axis(values, components, axis=-2)


def _one_hot_sum(values: Array, components: Array) -> Array:
    mask = component_mask(components, values.shape[-2])
    return jnp.sum(jnp.where(mask, values, 0), axis=-2)


def take_components(values: Array, components: Array) -> Array:
    """Select ``values[components[s, i], i]``: ``(K, n), (S, n) -> (S, n)``.

    Two equal formulations, a gather and a one-hot masked sum; :mod:`jpgpe.platforms` picks
    one per platform.
    """
    values = jnp.broadcast_to(values, (values.shape[-2], components.shape[-1]))
    forms = {"gather": _gather, "one_hot": _one_hot_sum}
    return platforms.take_components(forms, values, components)


def sample(key: Array, mixture: Mixture, num_samples: int) -> tuple[Array, Array]:
    """Draw θ from the mixture by choosing a component, then sampling it (Sec. II-D).

    Returns:
      ``(theta, components)`` of shapes ``(S, n)`` (float) and ``(S, n)`` (int).
    """
    centers, eps, components = sample_symmetric(key, mixture, num_samples)
    return centers + eps, components


def sample_symmetric(key: Array, mixture: Mixture, num_pairs: int, return_chosen: bool = False):
    """Symmetric pairs about the chosen components' means (Sec. II-F).

    For each pair and parameter a component k is chosen with probability π_ik and
    ε ~ N(0, σ_ik²); the pair is θ⁺ = μ_ik + ε and θ⁻ = μ_ik − ε. One random-bits call
    serves both the component choice and the noise.

    Returns:
      ``(centers, perturbations, components)``, each ``(num_pairs, n)``; with
      ``return_chosen`` also a :class:`Mixture` of ``(num_pairs, n)`` leaves holding the
      chosen components' π, μ (the centers) and σ.
    """
    shape, dtype = (num_pairs, mixture.num_params), mixture.means.dtype
    if mixture.num_components == 1:
        z = jax.random.normal(key, shape, dtype)
        components = jnp.zeros(shape, jnp.int32)
        pick = lambda values: jnp.broadcast_to(values, shape)
    else:
        u, z = _uniforms_and_normals(key, shape, dtype)
        components = _components_from_uniform(mixture, u)
        pick = lambda values: take_components(values, components)
    chosen = Mixture(*(pick(leaf) for leaf in mixture))
    out = (chosen.means, z * chosen.stds, components)
    return out + (chosen,) if return_chosen else out


def center(mixture: Mixture) -> Array:
    """The center of the search distribution: the mean of every parameter's heaviest
    component, ``(n,)``.

    For K = 1 this is the Gaussian's mean; for a mixture whose weights have converged to
    one component it is the distribution's most probable point.
    """
    best = jnp.argmax(mixture.weights, axis=-2)
    return take_components(mixture.means, best[None])[0]


def mixture_mean(mixture: Mixture) -> Array:
    """E[θ_i] = Σ_k π_ik μ_ik: ``(n,)``."""
    return (mixture.weights * mixture.means).sum(-2)


def mixture_variance(mixture: Mixture) -> Array:
    """Var[θ_i] = Σ_k π_ik (σ_ik² + μ_ik²) − E[θ_i]²: ``(n,)``."""
    second = (mixture.weights * (mixture.stds**2 + mixture.means**2)).sum(-2)
    return second - mixture_mean(mixture) ** 2
