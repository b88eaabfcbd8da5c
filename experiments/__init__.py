"""The paper's experiments: ``figures`` (one module per figure), ``studies`` (one-off
explorations), ``lib`` (shared helpers) and the tools ``reproduce``, ``sweep`` and
``multihost``, all run from the repository root with ``python -m experiments.<module>``."""
