"""Re-simulate the final search centres of Fig. 7 result folders with MJX (float32).

Fig. 7 runs the analytic twin for speed; this checks that the centres' classification holds
under MuJoCo MJX. Usage::

    python -m experiments.studies.pendulum_mjx_recheck results/fig7_pendulum ...
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from jpgpe.tasks.pendulum import Pendulum

from experiments.lib import pendulum_model


def recheck(folders) -> None:
    """Print, per Fig. 7 run set, the balancing centres under the twin and under MJX."""
    for d in folders:
        d = Path(d)
        task_kw = json.loads((d / "summary.json").read_text())["meta"]["task"]
        kw = pendulum_model.settings(task_kw)
        for f in sorted(d.glob("*_*.json")):
            if f.name == "summary.json":
                continue
            s = json.loads(f.read_text())
            w = np.array(s["final_center_params"])
            thr = s["threshold"]
            mjx = np.asarray(Pendulum(simulator="mjx", **kw).rollout(w))
            ana = np.asarray(s["final_center_return"])
            print(f"{d.name}/{f.stem}: damping={kw['damping']} balancing centres "
                  f"analytic {int((ana >= thr).sum())}/{len(w)}, "
                  f"MJX {int((mjx >= thr).sum())}/{len(w)}")
            print(f"  analytic returns {ana.tolist()}")
            print(f"  MJX returns      {mjx.tolist()}")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folders", nargs="+", type=Path,
                   help="Fig. 7 result folders (each with summary.json and <run>_<algorithm>.json)")
    args = p.parse_args(argv)
    missing = [str(d) for d in args.folders if not (d / "summary.json").is_file()]
    if missing:
        p.error(f"no summary.json in: {', '.join(missing)} "
                "(give folders written by experiments.figures.fig7_pendulum)")
    recheck(args.folders)


if __name__ == "__main__":
    main()
