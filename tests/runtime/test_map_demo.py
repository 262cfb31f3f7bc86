"""``prednav map demo`` writes its four pictures, and the perception bench cases run."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from stack.cli import main
from stack.runtime.tools.bench.perception import CASES
from stack.runtime.tools.perception_figures import BOUNDARY_RGB, REMOVED_RGB


def test_map_demo_writes_the_pictures(tmp_path: Path) -> None:
    rc = main(["map", "demo", "--out", str(tmp_path), "--generator", "l_turn", "--seed", "0",
               "--speed", "4", "--scale", "2"])
    assert rc == 0
    images = {name: np.asarray(Image.open(tmp_path / f"map_demo_{name}.png").convert("RGB"))
              for name in ("truth", "observed", "depth_raw", "depth_filtered")}
    assert images["truth"].shape == images["observed"].shape
    assert np.all(images["observed"] == BOUNDARY_RGB, axis=-1).sum() > 100
    assert np.all(images["depth_filtered"] == REMOVED_RGB, axis=-1).sum() > 100
    assert not np.all(images["depth_raw"] == REMOVED_RGB, axis=-1).any()


@pytest.mark.parametrize("name", sorted(CASES))
def test_bench_case_runs(name: str) -> None:
    fn = CASES[name]()
    assert fn() is not None
    assert fn() is not None
