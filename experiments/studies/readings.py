"""The readings factorial's own strategy variants: two readings the library does not offer.

The readings factorial (``docs/research/readings.md``) tries five open choices of the
paper; three of them are library options (σ rule, factor floor, initial σ). The other two
are defined here, on top of the library's classes:

* M = ``decay``: m is a running maximum whose gap above the baseline shrinks by γ_m every
  update unless a new reward refreshes it, ``best ← max(batch max, b + γ_m (best − b))``
  (γ_m = 1: the best reward seen, the library's reading). γ_m is the traced hyperparameter
  ``max_reward_decay``, so one vmapped run set holds several levels.
* B = ``before``: this batch's mean enters the baseline, ``b ← 0.9 b + 0.1 r̄``, before the
  factors use it (the library's reading, ``after``, updates b once the step is taken).
  ``baseline_timing`` is a static field.

:class:`ReadingSysMPGPE` and :class:`ReadingMPGPE` are the library's SyS-MPGPE and MPGPE
with these two choices; PGPE is ``ReadingSysMPGPE(num_components=1, lr_pi=1.0)`` (the
same maths as :class:`jpgpe.PGPE`). At γ_m = 1 and ``"after"`` they give the library's
results bit for bit (``tests/test_readings_factorial.py``).
"""
from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, NamedTuple

import jax.numpy as jnp

from jpgpe import MPGPE, SysMPGPE, validation
from jpgpe import normalization as norm
from jpgpe.strategies.mixture import BASELINE_DECAY

BASELINE_TIMINGS = ("after", "before")


class ReadingHyperparams(NamedTuple):
    """:class:`~jpgpe.strategies.mixture.MixtureHyperparams` and γ_m (``max_reward_decay``,
    in [0, 1]; 1: the best reward seen)."""

    lr_mu: Any
    lr_sigma: Any
    lr_pi: Any
    max_reward: Any
    min_factor: Any
    max_reward_decay: Any



def running_maximum(previous, batch_max, baseline, decay):
    """``max(batch_max, b + decay·(previous − b))``; ``previous`` itself where decay = 1 or
    before the first update (previous = −inf), so that decay = 1 is the best seen exactly."""
    shrunk = baseline + decay * (previous - baseline)
    decayed = jnp.where((decay == 1) | ~jnp.isfinite(previous), previous, shrunk)
    return jnp.maximum(decayed, batch_max)


class Reading:
    """The two readings as overrides of the library's hooks (a mixin placed before the
    library class; the subclass declares the fields ``baseline_timing`` and
    ``max_reward_decay``)."""

    Hyperparams: ClassVar[type] = ReadingHyperparams

    def __post_init__(self):
        if self.baseline_timing not in BASELINE_TIMINGS:
            raise ValueError(f"baseline_timing must be one of {list(BASELINE_TIMINGS)}, "
                             f"got {self.baseline_timing!r}")
        self._set("max_reward_decay", validation.scalar("max_reward_decay", self.max_reward_decay))
        super().__post_init__()

    def default_hyperparams(self) -> ReadingHyperparams:
        return ReadingHyperparams(*super().default_hyperparams(),
                                  max_reward_decay=self.max_reward_decay)

    def _check_hyperparam_values(self, hp: ReadingHyperparams) -> None:
        super()._check_hyperparam_values(hp)
        validation.in_unit_interval("max_reward_decay", hp.max_reward_decay, closed_right=True)

    def _reward_statistics(self, state, batch):
        """``(running maximum, m, baseline b for this update)`` under this reading."""
        baseline = jnp.where(state.num_updates == 0, batch.mean, state.baseline)
        if self.baseline_timing == "before":  # this batch enters b before the factors use it
            baseline = norm.moving_average(baseline, batch.mean,
                                           jnp.asarray(BASELINE_DECAY, baseline.dtype))
        hp = state.hyperparams
        best = running_maximum(state.best_reward, batch.max, baseline, hp.max_reward_decay)
        return best, norm.reference_maximum(hp.max_reward, best), baseline

    def _next_state(self, state, mixture, batch, baseline, best):
        new = super()._next_state(state, mixture, batch, baseline, best)
        if self.baseline_timing == "after":
            return new
        # "before": b already took this batch in; where no reward was finite it stays
        return new._replace(baseline=jnp.where(batch.any_finite, baseline, state.baseline))


@dataclasses.dataclass(frozen=True, repr=False)
class ReadingSysMPGPE(Reading, SysMPGPE):
    """:class:`jpgpe.SysMPGPE` with the readings M = decay (γ_m) and B = before."""

    baseline_timing: str = dataclasses.field(default="after", kw_only=True)
    max_reward_decay: float = dataclasses.field(default=1.0, kw_only=True)


@dataclasses.dataclass(frozen=True, repr=False)
class ReadingMPGPE(Reading, MPGPE):
    """:class:`jpgpe.MPGPE` with the readings M = decay (γ_m) and B = before."""

    baseline_timing: str = dataclasses.field(default="after", kw_only=True)
    max_reward_decay: float = dataclasses.field(default=1.0, kw_only=True)
