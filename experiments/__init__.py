"""Experiment scripts reproducing the figures of the Multimodal PGPE paper (one module per figure)."""
