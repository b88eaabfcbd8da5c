"""Re-encode committed result PNGs as :func:`experiments.lib.plots.save` writes new ones
(an adaptive 256-colour palette), and keep each folder's ``manifest.json`` file list true.

    python -m tools.compact_pngs results          # every PNG under results/ not yet paletted

A manifest whose folder changed gets its ``files`` list refreshed and a ``compacted``
record (date, commit); nothing else in it changes.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.lib import plots, records


def compact_tree(root: Path) -> list[Path]:
    """Re-encode the PNGs under ``root`` that are not paletted; returns those changed."""
    from PIL import Image

    changed = []
    for path in sorted(root.rglob("*.png")):
        with Image.open(path) as im:
            if im.mode == "P":
                continue
        plots.compact_png(path, path)
        changed.append(path)
    return changed


def refresh_manifests(changed: list[Path], what: str = "PNGs re-encoded by tools.compact_pngs",
                      key: str = "compacted") -> list[Path]:
    """Refresh the file list of the manifest in each changed file's folder or above it, and
    record ``what`` was done under ``key``."""
    folders = {m.parent for p in changed for m in _manifests_above(p)}
    meta = records.metadata()
    for folder in sorted(folders):
        path = folder / records.MANIFEST
        manifest = json.loads(path.read_text())
        manifest["files"] = records.list_files(folder, exclude=(records.MANIFEST,))
        manifest[key] = {"what": what, "date_utc": meta["date_utc"],
                         "git_commit": meta["git_commit"]}
        records.write_json(path, manifest)
    return sorted(folders)


def _manifests_above(path: Path):
    for folder in path.parents:
        if (folder / records.MANIFEST).is_file():
            yield folder / records.MANIFEST
            return


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("roots", nargs="+", type=Path)
    args = p.parse_args(argv)
    for root in args.roots:
        before = sum(f.stat().st_size for f in root.rglob("*.png"))
        changed = compact_tree(root)
        folders = refresh_manifests(changed)
        after = sum(f.stat().st_size for f in root.rglob("*.png"))
        print(f"{root}: {len(changed)} PNGs re-encoded, {before} -> {after} bytes; "
              f"{len(folders)} manifests refreshed")


if __name__ == "__main__":
    main()
