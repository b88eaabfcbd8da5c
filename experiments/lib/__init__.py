"""Helpers shared by the figures, studies and tools of experiments/ (and the benchmarks).

- :mod:`experiments.lib.cli`: argparse types, the shared parser and its parsing.
- :mod:`experiments.lib.records`: machine, versions, git, metadata, JSON, manifest.json.
- :mod:`experiments.lib.runs`: running a strategy, the curve files and their statistics.
- :mod:`experiments.lib.plots`: the paper-style curve plot.
- :mod:`experiments.lib.tables`: plain-text tables.
"""
