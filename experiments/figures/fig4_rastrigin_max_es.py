"""Fig. 4: SyS-MPGPE, PGPE and ES maximising the 200-D Rastrigin function.

Paper ("standard" meta-parameters): alpha_mu = alpha_sigma = 0.2, alpha_pi = 0.1; ES
population from a search in (6,36) ... (600,3600); 100 runs. Claim: maximising,
SyS-MPGPE >> ES >~ PGPE.

The ES search, the options and the files are those of
:mod:`experiments.figures._rastrigin_es` (shared with Fig. 3); the plot is ``fig4.png``.

    python -m experiments.figures.fig4_rastrigin_max_es            # paper size
    python -m experiments.figures.fig4_rastrigin_max_es --quick    # seconds
"""
from __future__ import annotations

from experiments import paper
from experiments.figures import _rastrigin_es

EXPERIMENT = "fig4_rastrigin_max_es"
FIGURE = paper.FIGURES["fig4"]


def main(argv=None) -> dict:
    return _rastrigin_es.run(argv, figure=FIGURE, experiment=EXPERIMENT, doc=__doc__,
                             module=__spec__.name)


if __name__ == "__main__":
    main()
