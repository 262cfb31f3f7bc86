"""The Ray executor runs the same batch on an existing (here: local) Ray cluster."""

import csv
from pathlib import Path

import pytest

from stack.runtime.batch.experiment import run_experiment
from stack.runtime.missions import parse_experiment

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'prednav[ray]'")

SPEC = parse_experiment({
    "name": "ray", "trials": 2, "worlds": ["straight"], "timeout_s": 3.0,
    "cells": [{"prediction": "none", "v_max": 3.0, "latency": "budget"}],
})


@pytest.fixture(scope="module")
def cluster():
    """A local Ray instance on loopback (started in this process; the executor connects to it)."""
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def test_ray_batch_matches_local(tmp_path: Path, cluster: str) -> None:
    run_experiment(SPEC, tmp_path / "ray", executor="ray", address=cluster, keep_logs=False)
    run_experiment(SPEC, tmp_path / "local", workers=1, keep_logs=False)

    def rows(d: Path) -> list[tuple[str, ...]]:
        with (d / "trials.csv").open() as f:
            return [(r["trial"], r["world"], r["outcome"], r["path_length_m"]) for r in csv.DictReader(f)]

    assert rows(tmp_path / "ray") == rows(tmp_path / "local")
