"""Repository tools, run from the repository root: ``reporting`` (records and tables shared
by the experiments and the benchmarks), ``mutation``, ``compact_pngs``, ``compact_results``."""
