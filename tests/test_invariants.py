"""The long-run invariants of ``benchmarks.check_invariants``, at a CI size: every strategy,
every reward source (Cauchy, ±1e30, alternating signs, a plateau, non-finite rewards, a
drifting level), every update judged: π on the simplex, σ > 0 and finite, the σ rule's
bound on one update's shrinkage, the ES's step bounds; also with post-step transforms
(:mod:`jpgpe.transforms`). The full check (10⁶ updates) is
``python -m benchmarks.check_invariants``."""
from __future__ import annotations

import jax
import numpy as np
import pytest

from benchmarks import check_invariants as ci
from jpgpe import transforms

UPDATES = 3000


@pytest.mark.parametrize("name", sorted(ci.strategies()))
def test_invariants_hold_at_every_update(name):
    strategy = ci.strategies()[name]()
    got = ci.check(name, strategy, UPDATES, jax.random.key(1))
    for row in got["rows"]:
        assert row["updates"] == UPDATES
        assert not row["violations"], row
    if name != "ES":
        # the sources do push the mixture: σ moved and, with K > 1, π moved off uniform
        stds = [r["min_std"] for r in got["rows"]]
        assert min(stds) < 0.5 * max(stds)
        if strategy.num_components > 1:
            assert min(r["min_weight"] for r in got["rows"]) < 0.5 / strategy.num_components
    else:
        hp = strategy.default_hyperparams()
        assert any(r["min_step"] == pytest.approx(hp.min_step) for r in got["rows"])


@pytest.mark.parametrize("name", ["SysMPGPE", "SysMPGPE-4pairs", "MPGPE"])
def test_invariants_hold_with_post_step_transforms(name):
    """Clipped means and pruned weights (exact zeros) keep π on the simplex and σ's rule."""
    strategy = transforms.chain(ci.strategies()[name](), transforms.bound_means(),
                                transforms.prune(0.05))
    got = ci.check(name, strategy, UPDATES, jax.random.key(1))
    for row in got["rows"]:
        assert row["updates"] == UPDATES
        assert not row["violations"], row
    assert min(r["min_weight"] for r in got["rows"]) == 0.0  # something was pruned


def test_the_judge_reports_each_broken_invariant():
    s = ci.strategies()["SysMPGPE"]()
    ok = dict(all_finite=True, simplex_error=1e-7, min_weight=1e-6, min_std=1e-3,
              min_std_ratio=0.85, min_step=np.inf, max_step=-np.inf)
    assert ci.violations(s, ok) == []
    for change, words in ((dict(all_finite=False), "non-finite"),
                          (dict(simplex_error=1e-3), "simplex"),
                          (dict(min_weight=-1e-9), "negative weight"),
                          (dict(min_std=0.0), "sigma not positive"),
                          (dict(min_std=np.nan), "sigma not positive"),
                          (dict(min_std_ratio=0.7), "shrank sigma")):
        found = ci.violations(s, {**ok, **change})
        assert len(found) == 1 and words in found[0], (change, found)
    # the shrinkage bound is the σ rule's: not claimed when σ also moves on negative factors
    assert ci.violations(ci.strategies()["SysMPGPE-sigma-all"](), {**ok, "min_std_ratio": 0.0}) == []
    es = ci.strategies()["ES"]()
    hp = es.default_hyperparams()
    fine = {**ok, "min_step": hp.min_step, "max_step": hp.max_step}
    assert ci.violations(es, fine) == []
    assert "step sizes" in ci.violations(es, {**fine, "max_step": 2 * hp.max_step})[0]
