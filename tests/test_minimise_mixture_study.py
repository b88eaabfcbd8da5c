"""The registered criteria of ``experiments.studies.minimise_mixture`` and its settings
(docs/research/minimise_mixture.md)."""
import numpy as np

from jpgpe import transforms

from experiments.studies import minimise_mixture as mm


def _rows(median_min, ci, max_min, reached):
    return [dict(setting="s", direction="minimise", runs=10, median_best=median_min,
                 median_ci95_lo=ci[0], median_ci95_hi=ci[1], max_best=max_min),
            dict(setting="s", direction="maximise", runs=10, reached=reached)]


def test_goal_needs_both_directions():
    assert mm.judge(_rows(8.0, (7.0, 9.0), 12.0, 10))["s"]["goal_met"]
    assert not mm.judge(_rows(8.0, (7.0, 9.0), 12.0, 9))["s"]["goal_met"]  # one run missed
    fail = mm.judge(_rows(10.0, (9.0, 11.0), 12.0, 10))["s"]
    assert not fail["goal_met"] and fail["minimise_marginal"]  # 10 is not below 10
    assert not mm.judge(_rows(8.0, (7.0, 9.0), 12.0, 10))["s"]["minimise_all_below_10"]


def test_bootstrap_interval_brackets_the_median():
    values = np.arange(1.0, 101.0)
    lo, hi = mm.bootstrap_median(values, seed=0)
    assert lo < np.median(values) < hi and hi - lo < 30
    assert mm.bootstrap_median(values, seed=0) == (lo, hi)  # seeded


def test_settings_build_the_transforms():
    remedy = mm.build(mm.SETTINGS["remedy"], 6)
    assert remedy.transforms == (transforms.bound_means(), transforms.prune(mm.PRUNE_BELOW))
    assert remedy.inner.init_std == "interval" and not remedy.inner.sigma_positive_only
    assert mm.build(mm.SETTINGS["prune"], 6).transforms == (transforms.prune(mm.PRUNE_BELOW),)
    assert not hasattr(mm.build(mm.SETTINGS["default"], 6), "transforms")
