"""Non-learned baselines for the hidden region (for ``prednav eval-predictor``).

keep_unknown: the observed window as it is (every hidden cell stays unknown) — what the planner
has without prediction.

wall_extension: straight walls continue. Observed occupied cells that belong to a straight run
of at least ``min_run`` cells along one of four directions (0, 90, 45, 135 degrees) — a
morphological opening of the occupied mask with a line kernel of that length and direction —
are extended along the run in both senses, cell by cell, through unknown cells only: the
extension stops at the first known cell (free space seen beyond the wall's end means the wall
ends, an occupied cell means it met another wall) or at the window's edge. Every other hidden
cell stays unknown (the baseline predicts walls, not free space).
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from stack.core import ConfigError
from stack.prediction.encoding import OCC, UNK, embed_center

DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))  # (row, col) steps: along x, along y, the diagonals


def keep_unknown(inputs: NDArray[np.uint8], output_cells: int) -> NDArray[np.uint8]:
    """(B, 120, 120) classes -> (B, 150, 150): the input embedded, hidden cells unknown."""
    return np.stack([embed_center(a, output_cells, UNK) for a in inputs])


def _line_kernel(d: tuple[int, int], n: int) -> NDArray[np.uint8]:
    k = np.zeros((n, n), np.uint8)
    c = n // 2
    for i in range(-c, n - c):
        k[c + i * d[0], c + i * d[1]] = 1
    return k


@lru_cache(maxsize=8)
def _lines(n: int, d: tuple[int, int]) -> NDArray[np.intp]:
    """Flat indices of the cells of every line of an n x n grid along ``d``, in walking order.

    Rows of the result are lines (rows, columns, diagonals or anti-diagonals); short diagonals
    are padded with ``n * n``, an index past the grid that callers map to a known, non-wall cell.
    """
    r, c = np.indices((n, n))
    if d == (0, 1):
        key, pos = r, c
    elif d == (1, 0):
        key, pos = c, r
    elif d == (1, 1):
        key, pos = c - r + n - 1, r
    else:
        key, pos = r + c, r
    lines = np.full((int(key.max()) + 1, n), n * n, dtype=np.intp)
    order = np.lexsort((pos.ravel(), key.ravel()))
    k = key.ravel()[order]
    slot = np.arange(k.size) - np.searchsorted(k, k)
    lines[k, slot] = order
    return lines


def _filled_after_walls(known: NDArray[np.bool_], run: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(lines, L) mask of unknown cells whose nearest known cell before them is a wall-run cell.

    A known cell at position j carries 2 j + run; the running maximum along the line is then the
    nearest known cell before each cell, its lowest bit whether that cell is a wall run."""
    code = np.where(known, 2 * np.arange(known.shape[1], dtype=np.int16) + run, np.int16(-1))
    last = np.maximum.accumulate(code, axis=1)
    return (last & 1).astype(bool) & (last >= 0) & ~known


def extend_walls(canvas: NDArray[np.uint8], min_run: int = 9) -> NDArray[np.uint8]:
    """(N, N) classes with straight observed walls extended through unknown cells (see module doc).

    Walking along a line, the extension fills an unknown cell exactly when the nearest known cell
    before it is part of a wall run; so each line is one running maximum (no cell-by-cell
    front), which keeps the baseline cheap enough to feed the network (stack/prediction/unet.py).
    """
    n = canvas.shape[0]
    if canvas.shape != (n, n):
        raise ConfigError(f"extend_walls: expected a square window, got {canvas.shape}")
    occ = (canvas == OCC).astype(np.uint8)
    known = np.append(canvas.ravel() != UNK, True)
    out = canvas.copy().ravel()
    for d in DIRECTIONS:
        run = cv2.morphologyEx(occ, cv2.MORPH_OPEN, _line_kernel(d, min_run)).astype(bool)
        if not run.any():
            continue
        lines = _lines(n, d)
        k, r = known[lines], np.append(run.ravel(), False)[lines]
        fill = _filled_after_walls(k, r) | _filled_after_walls(k[:, ::-1], r[:, ::-1])[:, ::-1]
        out[lines[fill]] = OCC
    return out.reshape(canvas.shape)


def wall_extension(inputs: NDArray[np.uint8], output_cells: int, min_run: int = 9) -> NDArray[np.uint8]:
    """(B, 120, 120) classes -> (B, 150, 150) with straight walls extended into the hidden region."""
    return np.stack([extend_walls(embed_center(a, output_cells, UNK), min_run) for a in inputs])
