"""jpgpe.checkpoint on its own: a round trip of any pytree, the atomic write, and the errors
that say what differs."""
from __future__ import annotations

import json
import os
import pathlib
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jpgpe
from jpgpe import checkpoint as ckpt
from jpgpe.tasks.rastrigin import rastrigin

#: a run checkpoint written by jpgpe 0.2.0: SysMPGPE(4, (-5.12, 5.12), num_components=3),
#: 2 runs, 40 evaluations, 2 log points, key(0)
V02 = pathlib.Path(__file__).parent / "data" / "checkpoint_v0.2.npz"

TREE = {"a": np.arange(6.0).reshape(2, 3), "b": (np.int32(7), np.array([True, False]))}
PRINT = {"strategy": "PGPE(3)", "num_runs": 2}


def test_round_trip_keeps_values_dtypes_and_extra(tmp_path):
    path = str(tmp_path / "sub" / "c.npz")  # the folder is created
    ckpt.save(path, TREE, PRINT, {"chunks_done": 4})
    like = {"a": jnp.zeros((2, 3), jnp.float32), "b": (np.int32(0), np.zeros(2, bool))}
    with pytest.raises(ckpt.CheckpointError, match="different state structure"):
        ckpt.load(path, like, dict(PRINT))  # float32 where float64 was saved
    like = {"a": np.zeros((2, 3)), "b": (np.int32(0), np.zeros(2, bool))}
    got, extra = ckpt.load(path, like, dict(PRINT))
    assert extra == {"chunks_done": 4}
    np.testing.assert_array_equal(got["a"], TREE["a"])
    assert got["b"][0] == 7 and got["b"][0].dtype == np.int32
    np.testing.assert_array_equal(got["b"][1], [True, False])
    ckpt.save(path, TREE, PRINT)
    assert ckpt.load(path, like, PRINT)[1] == {}


def test_the_write_goes_through_a_hidden_file_in_the_same_folder(tmp_path, monkeypatch):
    """A temporary file beside the checkpoint, renamed over it: a rename within one folder
    is atomic, and a process killed mid-write leaves the old checkpoint and a dot-file."""
    path = tmp_path / "c.npz"
    ckpt.save(str(path), TREE, PRINT, {"n": 1})
    before = path.read_bytes()
    renames = []
    real = os.replace

    def spy(src, dst):
        renames.append((src, dst))
        return real(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    ckpt.save(str(path), TREE, PRINT, {"n": 2})
    (src, dst), = renames
    assert os.path.dirname(src) == str(tmp_path) and os.path.basename(src).startswith(".")
    assert dst == str(path)

    def broken(file, **arrays):
        file.write(b"half a checkpoint")
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(KeyboardInterrupt):
        ckpt.save(str(path), TREE, PRINT, {"n": 3})
    assert sorted(os.listdir(tmp_path)) == ["c.npz"]  # no temporary file left behind
    assert path.read_bytes() != before and ckpt.load(str(path), TREE, PRINT)[1] == {"n": 2}


def test_a_fingerprint_that_differs_is_named_key_by_key(tmp_path):
    path = str(tmp_path / "c.npz")
    ckpt.save(path, TREE, PRINT)
    other = {"strategy": "PGPE(3)", "num_runs": 3, "seed": 1}
    with pytest.raises(ckpt.CheckpointError) as err:
        ckpt.load(path, TREE, other)
    msg = str(err.value)
    assert msg.startswith(f"checkpoint {path!r} belongs to a different run (")
    # both differing keys, including one that only this run has; not the equal one
    assert "num_runs: checkpoint has 2, this run has 3" in msg
    assert "seed: checkpoint has None, this run has 1" in msg and "strategy:" not in msg
    assert "; delete it or choose another checkpoint path to start afresh" in msg


@pytest.mark.parametrize("like", [
    {"a": np.zeros((2, 3)), "b": (np.int32(0),)},                    # another structure
    {"a": np.zeros((3, 2)), "b": (np.int32(0), np.zeros(2, bool))},   # another shape
    {"a": np.zeros((2, 3), np.float32), "b": (np.int32(0), np.zeros(2, bool))},  # dtype
])
def test_another_structure_shape_or_dtype_is_refused(tmp_path, like):
    path = str(tmp_path / "c.npz")
    ckpt.save(path, TREE, PRINT)
    with pytest.raises(ckpt.CheckpointError, match=(
            r"has a different state structure or shapes than this run "
            r"\(other strategy version or configuration\)$")):
        ckpt.load(path, like, PRINT)


@pytest.mark.parametrize("content, error", [(b"not a checkpoint", "ValueError"),
                                            (None, "FileNotFoundError"), ("no header", "KeyError")])
def test_unreadable_files_are_a_checkpoint_error(tmp_path, content, error):
    path = tmp_path / "c.npz"
    if content == "no header":
        np.savez(path, leaf_0=np.zeros(2))
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(ckpt.CheckpointError,
                       match=rf"is corrupt or not a jpgpe checkpoint \({error} while reading it\); "
                             "delete it or choose another checkpoint path to start afresh$"):
        ckpt.load(str(path), TREE, PRINT)
    assert isinstance(ckpt.CheckpointError("x"), ValueError)


def test_the_header_is_plain_json(tmp_path):
    """Readable without jpgpe: the fingerprint, the tree's structure and each leaf's shape
    and dtype, and the extra dict."""
    path = tmp_path / "c.npz"
    ckpt.save(str(path), TREE, PRINT, {"chunks_done": 3})
    with np.load(path, allow_pickle=False) as data:
        header = json.loads(str(data["__header__"]))
        assert sorted(data.files) == ["__header__", "leaf_0", "leaf_1", "leaf_2"]
    assert header["fingerprint"] == PRINT and header["extra"] == {"chunks_done": 3}
    assert header["leaves"] == [[[2, 3], "float64"], [[], "int32"], [[2], "bool"]]
    assert "PyTreeDef" in header["treedef"]


def test_the_strategy_is_named_first_when_it_differs(tmp_path):
    path = str(tmp_path / "c.npz")
    ckpt.save(path, TREE, {"a_first": 1, "strategy": {"strategy": "PGPE"}})
    with pytest.raises(ckpt.CheckpointError) as err:
        ckpt.load(path, TREE, {"a_first": 2, "strategy": {"strategy": "SysMPGPE"}})
    msg = str(err.value)
    assert msg.index("strategy PGPE vs SysMPGPE") < msg.index("a_first:")


def test_a_checkpoint_of_jpgpe_0_2_is_refused_with_the_reason(tmp_path):
    path = tmp_path / "old.npz"
    shutil.copy(V02, path)
    strategy = jpgpe.SysMPGPE(4, (-5.12, 5.12), num_components=3)
    with pytest.raises(ckpt.CheckpointError, match=r"written by jpgpe 0\.x; this jpgpe writes "
                       r"format 1 and cannot resume it .*delete the file to start afresh"):
        jpgpe.optimize(strategy, rastrigin, jax.random.key(0), num_evaluations=40,
                       num_runs=2, num_log_points=2, checkpoint_path=str(path), resume=True,
                       progress=False)


def test_a_format_1_run_checkpoint_resumes_and_names_its_strategy_by_fields(tmp_path):
    path = str(tmp_path / "run.npz")
    strategy = jpgpe.SysMPGPE(4, (-5.12, 5.12), num_components=3)
    kw = dict(num_evaluations=40, num_runs=2, num_log_points=2, checkpoint_path=path,
              progress=False)
    first = jpgpe.optimize(strategy, rastrigin, jax.random.key(0), **kw)
    header = json.loads(str(np.load(path)["__header__"]))["fingerprint"]
    assert header["format"] == ckpt.FORMAT
    assert header["strategy"] == {**strategy.fingerprint()} and header["strategy"]["num_components"] == 3
    again = jpgpe.optimize(jpgpe.SysMPGPE(4, (-5.12, 5.12), num_components=3), rastrigin,
                           jax.random.key(0), resume=True, **kw)
    np.testing.assert_array_equal(first.best_reward, again.best_reward)


def test_a_mismatch_names_the_strategies_then_the_fields_that_differ_in_decimal(tmp_path):
    """The fingerprint's hex floats (an exact comparison) are shown as decimals, and of a
    strategy or the hyperparameters only the fields that differ."""
    path = str(tmp_path / "c.npz")
    saved = {"strategy": jpgpe.PGPE(3, (-3.0, 3.0)).fingerprint(), "num_runs": 1,
             "hyperparams": {"lr_mu": [0.2.hex()], "lr_sigma": [0.2.hex()]}}
    ckpt.save(path, TREE, saved)
    other = jpgpe.transforms.chain(jpgpe.SysMPGPE(3, (-3.0, 3.0), num_components=3, lr_mu=0.1),
                                   jpgpe.transforms.prune(0.1))
    wanted = {**saved, "strategy": other.fingerprint(),
              "hyperparams": {"lr_mu": [0.1.hex()], "lr_sigma": [0.2.hex()]}}
    with pytest.raises(ckpt.CheckpointError) as err:
        ckpt.load(path, TREE, wanted)
    msg = str(err.value)
    assert msg.startswith(f"checkpoint {path!r} belongs to a different run (strategy PGPE vs "
                          "Transformed(SysMPGPE): checkpoint has {'num_components': 1, "
                          "'lr_mu': 0.2, 'lr_pi': 1.0}, this run has {'num_components': 3, "
                          "'lr_mu': 0.1, 'lr_pi': 0.1, 'transforms': [{'type': 'Prune', "
                          "'threshold': 0.1}]}; hyperparams: checkpoint has {'lr_mu': [0.2]}, "
                          "this run has {'lr_mu': [0.1]}); delete it")
    assert "0x" not in msg and "num_params" not in msg and "lr_sigma" not in msg
    # the comparison stays exact: floats equal in decimal to 17 digits but not in bits differ
    close = {**saved, "hyperparams": {"lr_mu": [(0.2 + 2 ** -55).hex()],
                                      "lr_sigma": [0.2.hex()]}}
    with pytest.raises(ckpt.CheckpointError, match=r"checkpoint has \{'lr_mu': \[0\.2\]\}, "
                                                   r"this run has \{'lr_mu': \[0\.2000"):
        ckpt.load(path, TREE, close)

