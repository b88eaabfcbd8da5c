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
import re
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
        raise CheckpointError(
            f"checkpoint {path!r} belongs to a different run "
            f"({_differences(saved, fingerprint)}); "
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


#: what ``float.hex`` writes (fingerprints store hyperparameters so, to compare exactly)
_HEX_FLOAT = re.compile(r"-?0x[0-9a-f]+(\.[0-9a-f]*)?p[+-]\d+|-?inf|nan")


def _differences(saved: dict, wanted: dict) -> str:
    """The entries in which two fingerprints differ, the strategy first; in a dict entry
    only its differing fields; numbers in decimal."""
    keys = sorted(set(saved) | set(wanted), key=lambda k: (k != "strategy", k))
    return "; ".join(_entry(k, saved.get(k), wanted.get(k)) for k in keys
                     if saved.get(k) != wanted.get(k))


def _entry(key: str, old, new) -> str:
    if not (isinstance(old, dict) and isinstance(new, dict)):
        return f"{key}: checkpoint has {_readable(old)!r}, this run has {_readable(new)!r}"
    head = key
    if key == "strategy" and _is_strategy(old) and _is_strategy(new):
        head = f"strategy {_class_name(old)} vs {_class_name(new)}"
        old, new = _strategy_fields(old), _strategy_fields(new)
        if old == new:
            return head
    old, new = _only_differing(old, new), _only_differing(new, old)
    return f"{head}: checkpoint has {_readable(old)!r}, this run has {_readable(new)!r}"


def _is_strategy(value) -> bool:
    """Whether ``value`` is a ``Strategy.fingerprint()``: a dict naming its class."""
    return isinstance(value, dict) and isinstance(value.get("strategy"), str)


def _class_name(fp: dict) -> str:
    """The strategy's class, with the strategies it wraps: ``Transformed(SysMPGPE)``."""
    inner = [_class_name(v) for v in fp.values() if _is_strategy(v)]
    return fp["strategy"] + (f"({', '.join(inner)})" if inner else "")


def _strategy_fields(fp: dict) -> dict:
    """The strategy's fields, those of the strategies it wraps in their place."""
    fields = {}
    for k, v in fp.items():
        if _is_strategy(v):
            fields.update(_strategy_fields(v))
        elif k != "strategy":
            fields[k] = v
    return fields


def _only_differing(mine: dict, theirs: dict) -> dict:
    missing = object()
    return {k: v for k, v in mine.items() if theirs.get(k, missing) != v}


def _readable(value):
    """``value`` with every ``float.hex`` string as the float it stands for (display only)."""
    if isinstance(value, dict):
        return {k: _readable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_readable(v) for v in value]
    if isinstance(value, str) and _HEX_FLOAT.fullmatch(value):
        return float.fromhex(value)
    return value
