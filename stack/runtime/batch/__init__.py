"""Experiment batches: running cells of trials, their statistics, and the held-out check."""
