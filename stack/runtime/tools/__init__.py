"""Tooling around the loop: benchmarks, figures, dataset collection, fine-tuning, scripted drives."""
