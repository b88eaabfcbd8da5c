"""Atomic checkpoints of pytrees as ``.npz`` files.

A checkpoint holds the leaves of a pytree, the tree's structure and a *fingerprint* (a
JSON-able dict describing the run it belongs to). :func:`load` checks both and raises a
:class:`CheckpointError` that says what differs, instead of restarting silently or
failing deep inside JAX. Writes go to a temporary file in the same folder, are flushed to
disk and then renamed over the old checkpoint, so a process killed mid-write leaves the
previous checkpoint intact.
"""
from __future__ import annotations

import json
import os
import tempfile
import zipfile

import jax
import numpy as np


#: the layout of run checkpoints that :func:`jpgpe.optimize` writes (its fingerprint's
#: ``format``); jpgpe 0.x wrote none
FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint that is unreadable or belongs to another run."""


def _describe_leaves(leaves) -> list:
    return [[list(np.shape(x)), str(np.asarray(x).dtype)] for x in leaves]


def save(path: str, tree, fingerprint: dict, extra: dict | None = None) -> None:
    """Atomically write ``tree`` (any pytree of arrays) with its fingerprint to ``path``."""
    leaves, treedef = jax.tree.flatten(tree)
    leaves = [np.asarray(x) for x in leaves]
    header = {
        "fingerprint": fingerprint,
        "treedef": str(treedef),
        "leaves": _describe_leaves(leaves),
        "extra": extra or {},
    }
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".ckpt-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, __header__=np.array(json.dumps(header)),
                     **{f"leaf_{i}": x for i, x in enumerate(leaves)})
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def load(path: str, like, fingerprint: dict):
    """Read a checkpoint written by :func:`save` into the structure of ``like``.

    Returns:
      ``(tree, extra)``.

    Raises:
      CheckpointError: unreadable file, or a fingerprint / structure / shape that differs
        from ``fingerprint`` and ``like``.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["__header__"]))
            leaves = [data[f"leaf_{i}"] for i in range(len(header["leaves"]))]
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, json.JSONDecodeError) as err:
        raise CheckpointError(f"checkpoint {path!r} is corrupt or not a jpgpe checkpoint "
                              f"({type(err).__name__} while reading it); delete it or choose "
                              "another checkpoint path to start afresh") from None
    saved = header["fingerprint"]
    _check_format(path, saved, fingerprint)
    if saved != fingerprint:
        diffs = [
            f"{k}: checkpoint has {saved.get(k)!r}, this run has {fingerprint.get(k)!r}"
            for k in sorted(set(saved) | set(fingerprint), key=lambda k: (k != "strategy", k))
            if saved.get(k) != fingerprint.get(k)
        ]
        raise CheckpointError(
            f"checkpoint {path!r} belongs to a different run ({'; '.join(diffs)}); "
            "delete it or choose another checkpoint path to start afresh (to run a finished "
            "run further, pass its result as optimize(..., warm_start=result))"
        )
    like_leaves, treedef = jax.tree.flatten(like)
    if header["treedef"] != str(treedef) or header["leaves"] != _describe_leaves(like_leaves):
        raise CheckpointError(
            f"checkpoint {path!r} has a different state structure or shapes than this run "
            "(other strategy version or configuration)"
        )
    return jax.tree.unflatten(treedef, leaves), header["extra"]


def _check_format(path: str, saved: dict, fingerprint: dict) -> None:
    """Raise a clear error for a checkpoint written in another format (jpgpe 0.x)."""
    if "format" not in fingerprint or saved.get("format") == fingerprint["format"]:
        return
    written = f"format {saved['format']}" if "format" in saved else "jpgpe 0.x"
    raise CheckpointError(
        f"checkpoint {path!r} was written by {written}; this jpgpe writes format "
        f"{fingerprint['format']} and cannot resume it (1.0 changed the strategies' state: "
        "fewer hyperparameters, no sampling or normalisation switches). Finish that run with "
        "the jpgpe version that wrote it, or delete the file to start afresh")
