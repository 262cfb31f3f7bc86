"""Depth gradient filter of the paper's Sec. IV-A: remove "ghost" pixels near sharp depth edges.

The paper: "The depth image gradients are calculated using a Sobel filter with a 5 x 5 kernel.
All pixels with a gradient magnitude larger than twice the median are discarded."

    g_x = Sobel_x(z),  g_y = Sobel_y(z)          (OpenCV, ksize = 5)
    |g| = sqrt(g_x^2 + g_y^2)
    drop pixel p  if  |g|(p) > median_factor x median{ |g|(q) : q valid }

Invalid pixels (0 = no return) are not depth: a wall next to a no-return region (the wall's top
against open space, the range limit) would otherwise show a jump to 0 and lose its border, and
the border magnitudes would inflate the median. So before the Sobel pass every invalid pixel
takes the value of its nearest valid pixel (an edge-replicating fill), the median is taken over
valid pixels only, and invalid pixels stay invalid. Real discontinuities between two surfaces,
where mixed pixels live, keep their large gradient and are removed.

``DepthFilterConfig.domain = "disparity"`` (the default; a deviation, README "Deviations") takes
the same gradient of 1 / z instead of z; ``"depth"`` is the paper's literal reading. In metric
depth a plane seen at a slant has a gradient that grows as z^2 / f (the floor: z^2 / (h f), a
wall at lateral offset d: z^2 / (d f)), so the 2 x median cut also removes the far floor and
walls seen at grazing angles, which in this simulator limits the mapped range to ~2 m (README,
"Simulation results"). In disparity, the quantity a stereo camera measures, every plane has a
constant gradient (1 / (h f), 1 / (d f)), and only discontinuities stand out against the
median. Measured along an L-turn's route: pixels kept at 0-1 / 1-2 / 2-3 m, depth 85 / 71 /
22 %, disparity 61 / 94 / 99 %.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import DepthFrame
from stack.core.config import DepthFilterConfig
from stack.perception.nearest_fill import fill_near_valid


def gradient_magnitude(depth_m: NDArray[np.float32], ksize: int = 5) -> NDArray[np.float32]:
    """(H, W) Sobel gradient magnitude of a depth image [m per px, Sobel-scaled].

    Invalid (0) pixels are filled from their nearest valid pixel first, so they add no edges to
    valid pixels (the fill reaches only the invalid pixels a valid pixel's kernel reads:
    perception/nearest_fill.py; the magnitude of an invalid pixel means nothing).
    """
    depth = np.asarray(depth_m, dtype=np.float32)
    valid = depth > 0
    if valid.any() and not valid.all():
        depth = fill_near_valid(depth, valid, ksize // 2)
    gx = cv2.Sobel(depth, cv2.CV_32F, 1, 0, ksize=ksize, borderType=cv2.BORDER_REPLICATE)
    gy = cv2.Sobel(depth, cv2.CV_32F, 0, 1, ksize=ksize, borderType=cv2.BORDER_REPLICATE)
    return np.asarray(cv2.magnitude(gx, gy), dtype=np.float32)


def drop_mask(depth_m: NDArray[np.float32], config: DepthFilterConfig | None = None) -> NDArray[np.bool_]:
    """(H, W) mask of the valid pixels the filter discards (all False when it is disabled)."""
    config = config or DepthFilterConfig()
    depth = np.asarray(depth_m, dtype=np.float32)
    valid = depth > 0
    if not config.enabled or not valid.any():
        return np.zeros(depth.shape, dtype=bool)
    signal = depth
    if config.domain == "disparity":
        signal = np.where(valid, 1.0 / np.where(valid, depth, 1.0), 0.0).astype(np.float32)
    mag = gradient_magnitude(signal, config.sobel_ksize)
    threshold = config.median_factor * float(np.median(mag[valid]))
    # A tiny floor keeps exactly flat synthetic images (median 0) from losing float round-off.
    return valid & (mag > max(threshold, 1e-6))


def filter_depth(frame: DepthFrame, config: DepthFilterConfig | None = None) -> DepthFrame:
    """The frame with the discarded pixels set to 0; the same frame when the filter is disabled."""
    config = config or DepthFilterConfig()
    if not config.enabled:
        return frame
    drop = drop_mask(frame.depth_m, config)
    depth = np.where(drop, np.float32(0.0), frame.depth_m).astype(np.float32)
    return dataclasses.replace(frame, depth_m=depth)
