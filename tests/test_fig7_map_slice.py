"""The exploratory Fig. 8 slice through a map folder's balancing final centres."""
import json

import numpy as np
import pytest

from experiments.studies import fig7_map_slice
from experiments.studies.fig7_design import design


def _folder(tmp_path, returns, omegas):
    variant = next(v for v in design() if v["name"] == fig7_map_slice.PYBRAIN_VARIANT)
    n = len(returns)
    centre = np.stack([np.full(n, 0.5), np.linspace(3, 5, n), np.asarray(omegas)], 1)
    np.savez(tmp_path / "runs.npz", group=np.array(["sys_mpgpe_k10"] * n),
             variant_index=np.full(n, variant["index"]), centre=centre,
             centre_return=np.asarray(returns, float))
    (tmp_path / "meta.json").write_text(json.dumps({"variants": [variant]}))
    return variant


def test_slice_at_the_median_omega_of_the_balancing_centres(tmp_path):
    _folder(tmp_path, returns=[300, 10, 260, 400], omegas=[30, 99, 40, 36])
    out = fig7_map_slice.main(["--folder", str(tmp_path), "--grid", "4"])
    assert out["centres"] == 3 and out["omega_weight"] == pytest.approx(36.0)
    assert (tmp_path / "fig8_slice_sys_mpgpe_k10.png").stat().st_size > 0


def test_no_balancing_centre_is_an_error(tmp_path, capsys):
    _folder(tmp_path, returns=[1, 2], omegas=[30, 40])
    with pytest.raises(SystemExit):
        fig7_map_slice.main(["--folder", str(tmp_path), "--grid", "4"])
    assert "no balancing final centre" in capsys.readouterr().err


def test_window_is_twice_the_points_range():
    assert fig7_map_slice.around(np.array([2.0, 4.0]), np.array([0.5, 0.5])) == \
        [1.0, 5.0, -0.5, 1.5]


def test_fig8_omega_weight_is_the_maps_balancing_centres_median():
    """Fig. 8's PyBrain slice (experiments.paper.FIG8_OMEGA_WEIGHTS) is the one this study
    draws from the committed 30-run map of the PyBrain variant."""
    from pathlib import Path

    from experiments import paper

    folder = Path(__file__).resolve().parent.parent / "results/fig7_map/cpu_pybrain_r30"
    if not (folder / "runs.npz").exists():
        pytest.skip("no committed map of the PyBrain variant")
    variant = next(v for v in design() if v["name"] == paper.FIG7_PYBRAIN_VARIANT)
    centres = fig7_map_slice.balancing_centres(folder, "sys_mpgpe_k10", variant)
    assert len(centres) == 26
    assert round(float(np.median(centres[:, 2])), 2) == paper.FIG8_OMEGA_WEIGHTS["pybrain"]
