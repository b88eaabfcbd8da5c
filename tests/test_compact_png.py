"""Result figures are written compact: a paletted PNG, and committed ones re-encoded with
their manifests kept true."""
import io
import json

import numpy as np
from PIL import Image

from experiments.lib import plots, records


def _figure():
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(4, 3), dpi=100)
    x = np.linspace(0, 10, 400)
    for k in range(5):
        ax.fill_between(x, np.sin(x + k) - 0.2, np.sin(x + k) + 0.2, alpha=0.3)
        ax.plot(x, np.sin(x + k))
    return plt, fig


def test_save_writes_a_paletted_png_of_the_same_size_and_fewer_bytes(tmp_path):
    plt, fig = _figure()
    raw = io.BytesIO()
    fig.savefig(raw, format="png")
    plots.save(fig, tmp_path / "f.png")
    plt.close(fig)
    with Image.open(tmp_path / "f.png") as im, Image.open(raw) as ref:
        assert im.mode == "P" and im.size == ref.size
        # the palette image looks like matplotlib's: mean colour error of a few levels
        err = np.abs(np.asarray(im.convert("RGB"), float) - np.asarray(ref.convert("RGB"), float))
        assert err.mean() < 2.0
    assert (tmp_path / "f.png").stat().st_size < 0.7 * len(raw.getvalue())


def test_compact_tool_reencodes_and_refreshes_the_manifest(tmp_path):
    from tools import compact_pngs

    plt, fig = _figure()
    folder = tmp_path / "fig"
    folder.mkdir()
    fig.savefig(folder / "a.png")
    plt.close(fig)
    (folder / "b.csv").write_text("x\n1\n")
    records.write_manifest(folder, records.metadata(), figure="f", experiment="e")
    before = json.loads((folder / "manifest.json").read_text())
    changed = compact_pngs.compact_tree(tmp_path)
    assert changed == [folder / "a.png"]
    assert compact_pngs.refresh_manifests(changed) == [folder]
    after = json.loads((folder / "manifest.json").read_text())
    sizes = {f["name"]: f["bytes"] for f in after["files"]}
    assert sizes == {"a.png": (folder / "a.png").stat().st_size, "b.csv": 4}
    assert sizes["a.png"] < {f["name"]: f["bytes"] for f in before["files"]}["a.png"]
    assert after["command"] == before["command"] and "compacted" in after
    assert compact_pngs.compact_tree(tmp_path) == []  # paletted PNGs are left alone
