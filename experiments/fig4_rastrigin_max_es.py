"""Fig. 4: SyS-MPGPE, PGPE and ES maximising the 200-D Rastrigin function.

Paper ("standard" meta-parameters): alpha_mu = alpha_sigma = 0.2, alpha_pi = 0.1; ES
population from a search in (6,36) ... (600,3600); 100 runs. Claim: maximising,
SyS-MPGPE >> ES >~ PGPE. Same options and files as ``fig3_rastrigin_min`` (which this
script shares its code with); the plot is ``fig4.png``.

    python -m experiments.fig4_rastrigin_max_es            # paper size
    python -m experiments.fig4_rastrigin_max_es --quick    # seconds
"""
from __future__ import annotations

import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from experiments.fig3_rastrigin_min import run

EXPERIMENT = "fig4_rastrigin_max_es"


def main(argv=None) -> dict:
    return run(argv, maximize=True, experiment=EXPERIMENT, doc=__doc__, fig="fig4")


if __name__ == "__main__":
    main()
