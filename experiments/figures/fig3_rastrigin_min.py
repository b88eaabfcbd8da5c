"""Fig. 3: SyS-MPGPE, PGPE and ES minimising the 200-D Rastrigin function.

Paper ("standard" meta-parameters): alpha_mu = alpha_sigma = 0.2, alpha_pi = 0.1; the ES's
population chosen by a search from (6,36) to (600,3600); 100 runs. Claim: minimising,
SyS-MPGPE ~ PGPE > ES (Fig. 4, maximising: SyS-MPGPE >> ES >~ PGPE).

The ES search, the options and the files are those of
:mod:`experiments.figures._rastrigin_es` (shared with Fig. 4); the plot is ``fig3.png``.

    python -m experiments.figures.fig3_rastrigin_min            # paper size
    python -m experiments.figures.fig3_rastrigin_min --quick    # seconds
"""
from __future__ import annotations

from experiments import paper
from experiments.figures import _rastrigin_es

EXPERIMENT = "fig3_rastrigin_min"
FIGURE = paper.FIGURES["fig3"]


def main(argv=None) -> dict:
    return _rastrigin_es.run(argv, figure=FIGURE, experiment=EXPERIMENT, doc=__doc__,
                             module=__spec__.name)


if __name__ == "__main__":
    main()
