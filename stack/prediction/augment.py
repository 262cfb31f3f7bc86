"""Random-rotation augmentation of training pairs (paper Sec. IV-A-4, Fig. 5).

Input and target are rotated together by the same angle about the robot's cell (the common
centre of the 120 input and 150 target windows), in class-index space with nearest-neighbour
interpolation: any other interpolation would blend the class indices (between occupied 0 and
unknown 2 lies free 1) and invent free space along every wall edge. The rotation brings cells
from outside the recorded windows into the corners; in the input they are unknown (the robot
has not seen them); in the target they are ``IGNORE`` so the loss neither rewards nor punishes
predictions there. After rotating, the input is cut back to its 120 x 120 square, so the network
always sees the input geometry it gets at run time.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError
from stack.prediction.encoding import IGNORE, UNK, center_crop, embed_center


def rotate_classes(classes: NDArray[np.uint8], angle_rad: float, fill: int) -> NDArray[np.uint8]:
    """(N, N) class indices rotated counter-clockwise by ``angle_rad`` about the centre cell.

    Nearest neighbour; cells that come from outside the array take ``fill``. The centre is cell
    (N // 2, N // 2) (where the robot lies), so a 90 degree turn is exactly ``np.rot90``.
    """
    n, m = classes.shape
    if n != m:
        raise ConfigError(f"rotate_classes: expected a square array, got {classes.shape}")
    c = float(n // 2)
    # rows grow along +y, so a counter-clockwise turn in the world is +angle in (x=col, y=row)
    deg = math.degrees(angle_rad)
    M = cv2.getRotationMatrix2D((c, c), -deg, 1.0)
    rotated = cv2.warpAffine(np.ascontiguousarray(classes, dtype=np.uint8), M, (n, n),
                             flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=int(fill))
    return np.asarray(rotated, dtype=np.uint8)


def rotate_pair(inp: NDArray[np.uint8], target: NDArray[np.uint8],
                angle_rad: float) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Rotate a (120, 120) input and a (150, 150) target (class indices) together.

    Returns the rotated input (120, 120; cells from outside the recorded window unknown) and
    the rotated target (150, 150; cells from outside ``IGNORE``).
    """
    n_in, n_out = inp.shape[0], target.shape[0]
    if inp.shape != (n_in, n_in) or target.shape != (n_out, n_out) or n_in > n_out:
        raise ConfigError(f"rotate_pair: bad shapes {inp.shape}, {target.shape}")
    if (n_out - n_in) % 2:
        raise ConfigError("rotate_pair: output and input sizes must differ by an even number of cells")
    canvas = embed_center(inp, n_out, UNK)
    rot_in = center_crop(rotate_classes(canvas, angle_rad, UNK), n_in)
    rot_target = rotate_classes(target, angle_rad, IGNORE)
    return np.ascontiguousarray(rot_in), rot_target


def mirror_pair(inp: NDArray[np.uint8], target: NDArray[np.uint8]) -> tuple[NDArray[np.uint8], NDArray[np.uint8]]:
    """Input and target mirrored left-right about their common centre (both sides are even, so
    the 120 window stays 15 cells inside the 150 one). A mirrored building is still a building;
    with the four right angles this gives all eight symmetries of the square grid, all exact."""
    return np.ascontiguousarray(inp[:, ::-1]), np.ascontiguousarray(target[:, ::-1])


def random_rotation(rng: np.random.Generator, mode: str = "continuous") -> float:
    """An angle drawn uniformly from [0, 2 pi), or (``"right_angles"``, ``"dihedral"``) from
    k x 90 degrees [rad].

    Continuous angles resample every wall onto the grid with nearest neighbour, so that most
    training walls are jagged diagonals, while the maps the robot builds are world-aligned
    (buildings mostly axis-aligned); right angles rotate exactly (``np.rot90``) and keep walls
    as the robot sees them."""
    if mode in ("right_angles", "dihedral"):
        return 0.5 * math.pi * int(rng.integers(4))
    if mode != "continuous":
        raise ConfigError(f"random_rotation: mode must be 'continuous', 'right_angles' or 'dihedral', got {mode!r}")
    return float(rng.uniform(0.0, 2.0 * math.pi))
