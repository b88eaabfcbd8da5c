"""The constructor options of the mixture strategies: validation, and the rules they name.

:class:`jpgpe.mixture_pgpe.MixturePGPE` checks each option here once, eagerly, and keeps
the one place where a named rule (``pi_step``, ``pair_rule``) becomes a number.
"""
from __future__ import annotations

import math

import optax

from . import validation
from .optimizers import paper_step


#: the rules for α_π (:func:`pi_step_size`)
PI_STEPS = ("fixed", "kl_matched")


def pi_step_size(rule: str, hp, num_components: int):
    """α_π under ``rule``: ``"fixed"``: ``hp.lr_pi``; ``"kl_matched"``: 2 α_σ / √(K − 1).

    The KL-matched step: a π step Δπ = α_π f (e_k − π) (Eq. 15/16 after renormalising)
    has KL ½ α_π² f² (K − 1) on average over the chosen k; the σ step of the same factor f
    has KL 2 α_σ² f² (log σ moves by α_σ f (ε²/σ² − 1)). Equal KL gives this α_π.
    docs/lab-notes/PI_STEP_PREREGISTRATION.md derives it.
    """
    if rule == "fixed" or num_components == 1:
        return hp.lr_pi
    return 2.0 * hp.lr_sigma / math.sqrt(num_components - 1)


#: ``pair_rule`` -> the factor c(P) on the sum of P pairs' contributions (one place for the
#: many-pair rule). "mean" is the paper's estimate averaged over pairs (Eq. 14-16); "sum"
#: is the mean at P times the step sizes (each pair keeps its one-pair pull); "sqrt" lies
#: between them. "sequential" sums too, but as P one-pair sub-steps
#: (:meth:`jpgpe.mixture_pgpe.MixturePGPE._sequential_tell`), so the factor is that of one pair.
PAIR_RULES = {"mean": lambda p: 1.0 / p, "sum": lambda p: 1.0, "sqrt": lambda p: 1.0 / math.sqrt(p),
              "sequential": lambda p: 1.0}


def pair_rule(sampling: str, pair_rule) -> str:
    pair_rule = validation.one_of("pair_rule", pair_rule, set(PAIR_RULES))
    if sampling != "symmetric" and pair_rule != "mean":
        raise ValueError(f"pair_rule={pair_rule!r} applies to sampling='symmetric' (it says "
                         "how pairs combine); baseline sampling averages its samples: use "
                         "pair_rule='mean'")
    return pair_rule


def responsibilities(sampling: str, responsibilities: str | None) -> str:
    if responsibilities is None:
        responsibilities = "simplified" if sampling == "symmetric" else "exact"
    responsibilities = validation.one_of("responsibilities", responsibilities,
                                         {"exact", "simplified"})
    if sampling == "symmetric" and responsibilities == "exact":
        raise ValueError(
            "symmetric sampling needs responsibilities='simplified': the full mixture is "
            "not symmetric about one mean (paper Sec. II-F); use sampling='baseline' for exact"
        )
    return responsibilities


def init_std(init_std, interval) -> float | None:
    """The initial σ: None (the default), a positive number, or ``"interval"``."""
    if isinstance(init_std, str):
        if init_std != "interval":
            raise ValueError(f"init_std must be None, a number > 0 or 'interval', got {init_std!r}")
        low, high = interval
        return (high - low) / 12**0.5
    if init_std is not None:
        validation.positive("init_std", init_std)
    return init_std


def draw_counts(sampling: str, num_pairs, num_samples) -> tuple[int, int]:
    """``(num_pairs, num_samples)``: the one that applies to ``sampling`` (default 1), 0 else."""
    used, other = ("num_pairs", "num_samples") if sampling == "symmetric" else (
        "num_samples", "num_pairs")
    given = {"num_pairs": num_pairs, "num_samples": num_samples}
    if given[other] is not None:
        raise ValueError(
            f"{other} does not apply to sampling={sampling!r}; use {used} "
            f"(pairs for 'symmetric', single samples for 'baseline')")
    count = validation.positive_int(used, 1 if given[used] is None else given[used])
    return (count, 0) if sampling == "symmetric" else (0, count)


def optimizer(optimizer):
    if optimizer is None:
        return paper_step()
    if not isinstance(optimizer, optax.GradientTransformation):
        raise TypeError(
            f"optimizer must be an optax.GradientTransformation (e.g. optax.adam(1.0)), "
            f"got {type(optimizer).__name__}"
        )
    return optimizer
