"""Throughput benchmarks of jpgpe: run each one as ``python -m benchmarks.<script>``.

``python -m benchmarks.run_all [--quick]`` runs them all, each in its own process.
:mod:`benchmarks.common` holds the timing and output conventions they share.
"""
