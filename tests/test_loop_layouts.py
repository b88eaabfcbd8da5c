"""``optimize(shard=...)`` in one process on one device: where the carry is placed, and the
size checks for any device count. (Several devices, in subprocesses: tests/test_sharding.py.)"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.sharding import NamedSharding, PartitionSpec, SingleDeviceSharding

import jpgpe
from jpgpe.loop import layouts


def sphere(x):
    return -jnp.sum(x ** 2, axis=-1)


def test_each_layout_places_the_final_state_as_it_says():
    s = jpgpe.SysMPGPE(3, (-1.0, 1.0), num_components=2, num_pairs=2)
    kw = dict(num_evaluations=40, num_runs=2, num_log_points=2, progress=False)
    plain = jpgpe.optimize(s, sphere, jax.random.key(0), **kw)
    for leaf in jax.tree.leaves(plain.final_state):
        assert isinstance(leaf.sharding, SingleDeviceSharding)
    for shard, spec in (("runs", PartitionSpec("runs")), ("pairs", PartitionSpec())):
        res = jpgpe.optimize(s, sphere, jax.random.key(0), shard=shard, **kw)
        for leaf in jax.tree.leaves(res.final_state):
            assert isinstance(leaf.sharding, NamedSharding), shard
            assert leaf.sharding.mesh.axis_names == (shard,)
        # the mixture keeps the carry's spec (XLA may drop it for the small leaves)
        for leaf in res.final_state.mixture:
            assert leaf.sharding.spec == spec, (shard, leaf.sharding.spec)
        # one device: the same numbers as no layout
        np.testing.assert_array_equal(res.best_params, plain.best_params)


def test_layouts_check_the_sizes_for_any_device_count():
    s = jpgpe.SysMPGPE(3, num_components=2, num_pairs=6)  # 12 rows, 6 pairs
    layouts.check_layout(None, s, 3, 4)  # no layout, nothing to divide
    layouts.check_layout("runs", s, 8, 4)
    layouts.check_layout("pairs", s, 3, 3)  # 12 rows and 6 pairs over 3 devices
    layouts.check_layout("pairs", s, 3, 2)
    with pytest.raises(ValueError, match=r"^shard='runs' needs num_runs divisible by the 4 "
                                        r"local devices, got 6$"):
        layouts.check_layout("runs", s, 6, 4)
    with pytest.raises(ValueError, match=r"^shard='pairs' needs the population axis divisible "
                                        r"by the 5 local devices, got 12 per update; use a "
                                        r"multiple of 5, or shard='runs' or None$"):
        layouts.check_layout("pairs", s, 5, 5)
    with pytest.raises(ValueError, match="pairs axis divisible by the 4 local devices, got 6"):
        layouts.check_layout("pairs", s, 4, 4)
    with pytest.raises(ValueError, match=r"^shard must be None, 'runs' or 'pairs', got 'rows'$"):
        layouts.check_layout("rows", s, 4, 1)
    # the real device count goes into the check: with one device everything divides
    for shard in ("runs", "pairs"):
        assert isinstance(layouts.make_layout(shard, s, 3), layouts.Layout)
