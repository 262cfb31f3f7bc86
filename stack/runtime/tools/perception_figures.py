"""Pictures of the perception stage for ``prednav map demo``: the observed map with the edge of
its known region, and depth images before and after the Sec. IV-A gradient filter.

Maps use stack.world.render's colours (free white, occupied black, unknown grey, +y up); depth
images use OpenCV's TURBO colour map over [0, range] m, no return black, and pixels the filter
removed magenta.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import UNKNOWN, OccupancyGrid, Pose2D
from stack.runtime.tools.scripted_drive import FramePair
from stack.world.render import render, to_pixels

Colour = tuple[int, int, int]
BOUNDARY_RGB: Colour = (230, 0, 0)
TRAJECTORY_RGB: Colour = (40, 90, 230)
REMOVED_RGB: Colour = (255, 0, 255)
NO_RETURN_RGB: Colour = (0, 0, 0)


def observed_map_image(grid: OccupancyGrid, poses: tuple[Pose2D, ...] = (), scale: int = 2) -> NDArray[np.uint8]:
    """(H * scale, W * scale, 3) RGB image of an observed map: the boundary of its known region
    in red and the driven trajectory in blue."""
    img = render(grid, scale)
    known = (grid.data != UNKNOWN).astype(np.uint8)[::-1]
    big = np.repeat(np.repeat(known, scale, axis=0), scale, axis=1)
    # Traced one pixel outside the known region, so that the walls it ends at stay visible.
    big = cv2.dilate(big, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(big, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, contours, -1, BOUNDARY_RGB, 1)
    if len(poses) >= 2:
        xy = np.array([[p.x, p.y] for p in poses])
        pts = np.round(to_pixels(grid, xy, scale)).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, TRAJECTORY_RGB, max(1, scale // 2), cv2.LINE_AA)
    return img


def depth_image(depth_m: NDArray[np.float32], range_m: float, removed: NDArray[np.bool_] | None = None,
                scale: int = 4) -> NDArray[np.uint8]:
    """(H * scale, W * scale, 3) RGB colour-mapped depth image with a depth scale bar below."""
    z = np.asarray(depth_m, dtype=np.float64)
    level = np.clip(z / range_m, 0.0, 1.0)
    bgr = cv2.applyColorMap(np.round(level * 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    img = bgr[..., ::-1].copy()
    img[z <= 0] = NO_RETURN_RGB
    if removed is not None:
        img[removed] = REMOVED_RGB
    img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
    return np.concatenate([img, _depth_bar(img.shape[1], range_m)], axis=0)


def removed_pixels(pair: FramePair) -> NDArray[np.bool_]:
    """Pixels with a return before the filter and none after it."""
    return (pair.raw.depth_m > 0) & (pair.filtered.depth_m <= 0)


def mixed_pixels(depth_m: NDArray[np.float32], jump_ratio: float = 0.15) -> NDArray[np.bool_]:
    """Pixels that look like mixed ("ghost") pixels: valid, and off both horizontal neighbours
    by more than ``jump_ratio`` x their depth, on opposite sides (between foreground and
    background)."""
    z = np.asarray(depth_m, dtype=np.float64)
    out = np.zeros(z.shape, dtype=bool)
    c, left, right = z[:, 1:-1], z[:, :-2], z[:, 2:]
    valid = (c > 0) & (left > 0) & (right > 0)
    between = (c - left) * (right - c) > 0
    far_off = (np.abs(c - left) > jump_ratio * c) & (np.abs(c - right) > jump_ratio * c)
    out[:, 1:-1] = valid & between & far_off
    return out


def showcase_frame(frames: tuple[FramePair, ...]) -> int:
    """Index of the frame in which the filter removed the most mixed-looking pixels (where it
    removed none of those, the frame in which it removed the most pixels)."""
    if not frames:
        raise ValueError("showcase_frame: no frames")
    counts = [int((mixed_pixels(f.raw.depth_m) & removed_pixels(f)).sum()) for f in frames]
    if max(counts) == 0:
        counts = [int(removed_pixels(f).sum()) for f in frames]
    return int(np.argmax(counts))


def _depth_bar(width: int, range_m: float) -> NDArray[np.uint8]:
    """A 34 px strip: the colour map from 0 to ``range_m`` with labels every metre."""
    bar_h, strip = 12, 34
    ramp = np.linspace(0, 255, width).astype(np.uint8)[None, :].repeat(bar_h, axis=0)
    colours = cv2.applyColorMap(ramp, cv2.COLORMAP_TURBO)[..., ::-1]
    out = np.full((strip, width, 3), 255, dtype=np.uint8)
    out[4:4 + bar_h] = colours
    for metre in range(int(range_m) + 1):
        x = int(round(metre / range_m * (width - 1)))
        cv2.line(out, (x, 4 + bar_h), (x, 4 + bar_h + 3), (0, 0, 0), 1)
        label = f"{metre} m"
        tx = min(max(x - 10, 0), width - 28)
        cv2.putText(out, label, (tx, strip - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA)
    return out
