"""Class encoding of occupancy windows for the U-Net (paper Sec. IV-A-2/3).

Three classes, as the paper's loss: index 0 occupied, 1 free, 2 unknown (ROS codes 100 / 0 / -1;
codes >= 50 count as occupied, other non-negative codes as free). The network input is the
one-hot of these classes on a 256 x 256 canvas: the 120 x 120 observed window at the centre of
the 150 x 150 output window (15 unknown cells each side), that window at the centre of the
canvas (53 unknown cells each side). Why 256 and not 128 or a resize: stack/prediction/unet.py.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stack.core import FREE, OCCUPIED, UNKNOWN, ConfigError

OCC, FRE, UNK = 0, 1, 2  # class indices
IGNORE = 255  # target label of cells outside the data (rotation padding); the loss skips them
CLASS_NAMES = ("occupied", "free", "unknown")
CODES = np.array([OCCUPIED, FREE, UNKNOWN], dtype=np.int8)  # class index -> ROS code


def codes_to_classes(codes: NDArray[np.int8]) -> NDArray[np.uint8]:
    """(H, W) ROS codes -> (H, W) class indices 0 occupied / 1 free / 2 unknown."""
    c = np.asarray(codes)
    out = np.full(c.shape, FRE, dtype=np.uint8)
    out[c < 0] = UNK
    out[c >= 50] = OCC
    return out


def classes_to_codes(classes: NDArray[np.uint8]) -> NDArray[np.int8]:
    """(H, W) class indices -> (H, W) ROS codes (100 / 0 / -1)."""
    c = np.asarray(classes)
    if c.size and int(c.max()) > UNK:
        raise ConfigError(f"classes_to_codes: class indices must be 0..2, got max {int(c.max())}")
    return CODES[c]


def embed_center(inner: NDArray[np.uint8], size: int, fill: int = UNK) -> NDArray[np.uint8]:
    """``inner`` (h, w) at the centre of a ``size`` x ``size`` array filled with ``fill``.

    The offset is (size - h) // 2, which puts the 120 window 15 cells inside the 150 window,
    the same geometry as stack.core.window's robot-centred windows.
    """
    h, w = inner.shape
    if h > size or w > size:
        raise ConfigError(f"embed_center: {inner.shape} does not fit in {size} x {size}")
    out = np.full((size, size), fill, dtype=np.uint8)
    r, c = (size - h) // 2, (size - w) // 2
    out[r:r + h, c:c + w] = inner
    return out


def center_crop(arr: NDArray, size: int) -> NDArray:
    """The central ``size`` x ``size`` block of the last two axes (inverse of embed_center)."""
    h, w = arr.shape[-2:]
    r, c = (h - size) // 2, (w - size) // 2
    return arr[..., r:r + size, c:c + size]
