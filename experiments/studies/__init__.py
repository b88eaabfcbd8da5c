"""One-off explorations beside the figures (``python -m experiments.studies.<module>``)."""
