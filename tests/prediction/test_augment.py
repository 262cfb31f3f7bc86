"""Random-rotation augmentation: codes stay valid, input and target stay aligned (Sec. IV-A-4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stack.core import ConfigError
from stack.core.config import PredictionTrainConfig
from stack.prediction.augment import mirror_pair, random_rotation, rotate_classes, rotate_pair
from stack.prediction.encoding import FRE, IGNORE, OCC, UNK, center_crop


def _pair(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    target = rng.choice(np.array([OCC, FRE, UNK], np.uint8), size=(150, 150), p=[0.2, 0.5, 0.3])
    inp = center_crop(target, 120).copy()
    inp[rng.random(inp.shape) < 0.3] = UNK  # the robot saw less than the final map
    return inp, target


@settings(max_examples=25, deadline=None)
@given(st.floats(0.0, 2 * math.pi), st.integers(0, 1000))
def test_rotation_keeps_codes_valid_and_aligned(angle: float, seed: int) -> None:
    inp, target = _pair(seed)
    rin, rtg = rotate_pair(inp, target, angle)
    assert rin.shape == (120, 120) and rtg.shape == (150, 150)
    assert set(np.unique(rin)) <= {OCC, FRE, UNK}  # nearest: no blended class indices
    assert set(np.unique(rtg)) <= {OCC, FRE, UNK, IGNORE}
    # wherever the rotated input knows a cell, the rotated target holds the same class there
    inner = center_crop(rtg, 120)
    known = rin != UNK
    assert known.any()
    np.testing.assert_array_equal(rin[known], inner[known])


def test_quarter_turn_moves_plus_x_to_plus_y_and_pads_unknown_or_ignore() -> None:
    grid = np.full((150, 150), FRE, np.uint8)
    grid[75, 80] = OCC  # 5 cells along +x (col) from the robot cell (75, 75)
    rot = rotate_classes(grid, math.pi / 2, UNK)
    assert np.argwhere(rot == OCC).tolist() == [[80, 75]]  # now 5 cells along +y (row)
    inp = center_crop(grid, 120).copy()
    rin, rtg = rotate_pair(inp, grid, math.pi / 4)
    assert rtg[0, 0] == IGNORE and rtg[75, 75] == FRE  # corners came from outside the window
    assert rin[0, 0] == UNK  # ... and the robot has not seen them
    assert (rotate_classes(grid, 0.0, UNK) == grid).all()


def test_random_rotation_modes() -> None:
    rng = np.random.default_rng(0)
    right = {round(random_rotation(rng, "right_angles"), 9) for _ in range(200)}
    assert right == {round(k * math.pi / 2, 9) for k in range(4)}
    cont = [random_rotation(rng) for _ in range(200)]
    assert all(0.0 <= a < 2 * math.pi for a in cont) and len({round(a, 3) for a in cont}) > 150
    with pytest.raises(ConfigError, match="mode"):
        random_rotation(rng, "diagonal")
    with pytest.raises(ConfigError, match="rotation"):
        PredictionTrainConfig(rotation="diagonal")


def test_mirror_keeps_input_and_target_aligned_about_the_robot() -> None:
    inp, target = _pair(3)
    min_, mtg = mirror_pair(inp, target)
    np.testing.assert_array_equal(center_crop(mtg, 120)[min_ != UNK], min_[min_ != UNK])
    grid = np.full((150, 150), FRE, np.uint8)
    grid[75, 80] = OCC  # 5 cells along +x of the robot's cell
    _, m = mirror_pair(center_crop(grid, 120).copy(), grid)
    assert np.argwhere(m == OCC).tolist() == [[75, 69]]  # 5 cells along -x of the centre line 74.5


def test_dihedral_batches_contain_mirror_images(tiny_data) -> None:  # type: ignore[no-untyped-def]
    from stack.prediction.dataset import WindowDataset
    from stack.prediction.training import make_batch

    data = WindowDataset([tiny_data.out_dir])
    idx = np.zeros(64, dtype=int)  # one pair, drawn 64 times
    a, t = data.inputs[0], data.targets[0]
    images = {rotate_pair(a, t, k * math.pi / 2)[1].tobytes() for k in range(4)}
    mirrored = {mirror_pair(*rotate_pair(a, t, k * math.pi / 2))[1].tobytes() for k in range(4)}
    _, y_right = make_batch(data, idx, np.random.default_rng(0), True, 150, "right_angles")
    _, y_dihedral = make_batch(data, idx, np.random.default_rng(0), True, 150, "dihedral")
    right = {y.numpy().astype(np.uint8).tobytes() for y in y_right}
    dihedral = {y.numpy().astype(np.uint8).tobytes() for y in y_dihedral}
    assert right <= images and not right & (mirrored - images)
    assert dihedral <= images | mirrored and dihedral & (mirrored - images)
