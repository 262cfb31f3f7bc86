"""Wilson intervals (golden values) and the telemetry log's round trip and crash tolerance."""

from pathlib import Path

import numpy as np
import pytest

from stack.core import OccupancyGrid, Pose2D
from stack.runtime.batch.stats import wilson_interval
from stack.runtime.telemetry import TelemetryWriter, decode_grid, encode_grid, read_records


def test_wilson_golden() -> None:
    # Reference values: Wilson (1927) score interval, z = 1.96 (e.g. statsmodels proportion_confint).
    lo, hi = wilson_interval(5, 5)
    assert lo == pytest.approx(0.5655, abs=1e-4) and hi == 1.0
    lo, hi = wilson_interval(1, 5)
    assert lo == pytest.approx(0.0362, abs=1e-4) and hi == pytest.approx(0.6245, abs=1e-4)
    lo, hi = wilson_interval(15, 30)
    assert lo == pytest.approx(0.3315, abs=1e-4) and hi == pytest.approx(0.6685, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(6, 5)


def test_grid_codec_round_trip() -> None:
    rng = np.random.default_rng(0)
    data = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(37, 51))
    g = OccupancyGrid(data, 0.05, Pose2D(-1.5, 2.0, 0.25))
    back = decode_grid(encode_grid(g))
    assert np.array_equal(back.data, g.data) and back.origin == g.origin and back.resolution == 0.05


def test_log_survives_a_torn_last_line(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    with TelemetryWriter(path) as w:
        w.write("header", 0.0, world="x")
        w.write("poses", 0.1, rows=np.array([[0.1, 1.0, 2.0]]))
    with path.open("a") as f:
        f.write('{"kind": "poses", "t": 0.2, "rows": [[0.2, 1')  # the process died mid-write
    recs = list(read_records(path))
    assert [r["kind"] for r in recs] == ["header", "poses"]
    assert recs[1]["rows"] == [[0.1, 1.0, 2.0]]
