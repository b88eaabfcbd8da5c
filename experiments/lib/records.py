"""An experiment's result folder: its manifest and summary, over :mod:`tools.reporting`.

The records every result shares (machine, versions, git, metadata, JSON and CSV files) are
:mod:`tools.reporting`'s, and are importable from here too::

    from experiments.lib import records
    meta = records.metadata(args)      # command, seed, versions, machine, git, date
    records.write_json(path, obj)      # strict, indented JSON; numpy values converted
    records.write_manifest(out, meta, figure="fig2", experiment="fig2_rastrigin_max")
    records.write_summary(out, meta, rows, figure="fig2", experiment=...)  # both, at the end
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

from tools.reporting import (  # noqa: F401 - the shared records, re-exported
    REPO_ROOT, RESULTS_ROOT, VERSIONED, command_line, cpu_model, cpu_usable, elapsed, git,
    git_commit, git_dirty, json_default, machine_info, metadata, source_digest, version_of,
    versions, write_csv, write_json)

MANIFEST = "manifest.json"


def list_files(folder: Path | str, *, exclude: Sequence[str] = ()) -> list[dict[str, Any]]:
    """``[{"name": relative path, "bytes": size}, ...]`` of every file under ``folder``."""
    folder = Path(folder)
    return [{"name": p.relative_to(folder).as_posix(), "bytes": p.stat().st_size}
            for p in sorted(folder.rglob("*"))
            if p.is_file() and p.relative_to(folder).as_posix() not in exclude]


def write_manifest(out_dir: Path | str, meta: Mapping[str, Any], *, figure: str,
                   experiment: str, model: str | None = None) -> Path:
    """Write ``<out_dir>/manifest.json``: what made the folder, and the files it holds.

    Fields: figure, experiment, model (where given: the pendulum model of Figs. 7/8),
    command, seed, git_commit, jpgpe_source_sha1, versions, machine, date_utc (all from
    ``meta``, a :func:`metadata` record), wall_s (``meta``'s own ``wall_s`` if it has one,
    e.g. a folder analysed again later, else the seconds since ``meta`` was made) and files
    (name and size of every other file in the folder).
    """
    out_dir = Path(out_dir)
    manifest = {"figure": figure, "experiment": experiment,
                **({} if model is None else {"model": model}),
                **{k: meta.get(k) for k in ("command", "seed", "git_commit",
                                            "jpgpe_source_sha1", "versions", "machine",
                                            "date_utc")},
                "wall_s": meta.get("wall_s", elapsed(meta)),
                "files": list_files(out_dir, exclude=(MANIFEST,))}
    return write_json(out_dir / MANIFEST, manifest)


def write_summary(out_dir: Path | str, meta: Mapping[str, Any], rows: Sequence[Mapping], *,
                  figure: str, experiment: str, **fields: Any) -> Path:
    """A figure's last files: ``summary.json``, then ``manifest.json`` (see above).

    ``summary.json`` holds ``wall_s_total`` (seconds since ``meta`` was made), the table
    ``rows``, ``fields`` and ``meta``. Returns the summary's path.
    """
    out_dir = Path(out_dir)
    path = write_json(out_dir / "summary.json",
                      {"wall_s_total": elapsed(meta), "rows": list(rows), **fields,
                       "meta": dict(meta)})
    write_manifest(out_dir, meta, figure=figure, experiment=experiment)
    return path
