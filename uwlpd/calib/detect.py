"""Checkerboard corners in color and thermal images, in corresponding order.

Detection runs on a working copy whose longer side is about :data:`WORK_SIDE_PX` (large photos
are shrunk, tiny frames enlarged) and the corners are refined at full resolution. Three
detectors are tried from cheap to thorough: the classic one with ``CALIB_CB_FAST_CHECK``
(~10 ms on a frame without a board), the classic one without it, and
``findChessboardCornersSB``. Recordings use the cheap one as a pre-filter (see
:func:`uwlpd.calib.calibrate.detect_view`).
"""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.meta.calibration import BoardSpec

WORK_SIDE_PX = 1024
"""Longer side of the copy the detectors search, px."""
MIN_WORK_SIDE_PX = 480
"""Smaller images are enlarged to this longer side before searching, px."""

_CLASSIC = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.01)


def to_gray_u8(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8 gray from an RGB or gray image of 8 or 16 bits (16 bits stretched by percentile)."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    if gray.dtype == np.uint8:
        return np.asarray(gray)
    return thermal_to_u8(gray, invert=False)


def thermal_to_u8(counts: np.ndarray, invert: bool = True) -> np.ndarray:
    """Normalize a thermal frame to 8 bits by its own 1st-99th percentile, inverted by default.

    Warm (dark) squares of a lit board become dark again after inversion, so the detector sees
    the board as a camera would.
    """
    values = counts.astype(np.float32)
    lo, hi = np.percentile(values, [1.0, 99.0])
    scaled = np.clip((values - lo) / max(float(hi - lo), 1e-6), 0.0, 1.0)
    out = (scaled * 255.0 + 0.5).astype(np.uint8)
    return np.asarray(255 - out) if invert else out


def find_corners(gray: np.ndarray, board: BoardSpec, *, thorough: bool = True) -> np.ndarray | None:
    """Sub-pixel inner corners of ``board`` in an 8-bit gray image, (N, 2) float32, or ``None``.

    Args:
        thorough: try every detector; otherwise only the classic one with ``FAST_CHECK``.
    """
    scale = _work_scale(gray.shape)
    work = gray if scale == 1.0 else cv2.resize(
        gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)
    found = _detect(work, board, thorough)
    if found is None:
        return None
    corners = _refine(work, found, board)
    if scale < 1.0:  # the corners again at full resolution
        corners = _refine(gray, (corners + 0.5) / scale - 0.5, board)
    elif scale > 1.0:
        corners = (corners + 0.5) / scale - 0.5
    return np.asarray(corners, dtype=np.float32).reshape(-1, 2)


def _work_scale(shape: tuple[int, ...]) -> float:
    side = max(shape[0], shape[1])
    if side > WORK_SIDE_PX:
        return WORK_SIDE_PX / side
    return MIN_WORK_SIDE_PX / side if side < MIN_WORK_SIDE_PX else 1.0


def _detect(work: np.ndarray, board: BoardSpec, thorough: bool) -> np.ndarray | None:
    size = (board.cols, board.rows)
    ok, corners = cv2.findChessboardCorners(work, size, flags=_CLASSIC | cv2.CALIB_CB_FAST_CHECK)
    if ok and corners is not None:
        return np.asarray(corners, np.float32).reshape(-1, 2)
    if not thorough:
        return None
    ok, corners = cv2.findChessboardCorners(work, size, flags=_CLASSIC)
    if ok and corners is not None:
        return np.asarray(corners, np.float32).reshape(-1, 2)
    ok, corners = cv2.findChessboardCornersSB(work, size, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    return np.asarray(corners, np.float32).reshape(-1, 2) if ok and corners is not None else None


def _refine(gray: np.ndarray, corners: np.ndarray, board: BoardSpec) -> np.ndarray:
    """Corners refined with ``cornerSubPix``, the window a third of the smallest square."""
    grid = corners.reshape(board.rows, board.cols, 2)
    steps = np.concatenate([np.linalg.norm(np.diff(grid, axis=0), axis=2).ravel(),
                            np.linalg.norm(np.diff(grid, axis=1), axis=2).ravel()])
    win = int(np.clip(float(steps.min()) / 3.0, 2, 25))
    pts = np.ascontiguousarray(corners.reshape(-1, 1, 2), dtype=np.float32)
    refined = cv2.cornerSubPix(gray, pts, (win, win), (-1, -1), _SUBPIX)
    return np.asarray(refined, np.float64).reshape(-1, 2)


def find_thermal_corners(thermal: np.ndarray, board: BoardSpec, *, thorough: bool = True) -> np.ndarray | None:
    """Corners in a thermal image (uint16 counts or uint8), trying both polarities."""
    for invert in (True, False):
        corners = find_corners(thermal_to_u8(thermal, invert=invert), board, thorough=thorough)
        if corners is not None:
            return corners
    return None


def orient_like(points: np.ndarray, reference: np.ndarray, board: BoardSpec) -> np.ndarray:
    """Reorder ``points`` so that its corners correspond to ``reference``'s.

    The detector may start a grid at any corner; a 180° turn of the order fits an affine as
    well as the right one, so the residual cannot decide. The board's orientation does: the
    two cameras look at the scene from nearly the same side and upright, so the grid's row and
    column directions must point the same way in both images. Among the four orderings of the
    grid (as found, reversed rows, reversed columns, both), the one whose row and column
    directions agree best with the reference is chosen. A square board (cols = rows) may also
    come out transposed; its four transposed orderings are tried too.
    """
    grid = points.reshape(board.rows, board.cols, 2)
    ref = reference.reshape(board.rows, board.cols, 2)
    grids = [grid, grid.transpose(1, 0, 2)] if board.rows == board.cols else [grid]
    best, best_score = points, -np.inf
    for base in grids:
        for flip_rows in (False, True):
            for flip_cols in (False, True):
                cand = base[::-1] if flip_rows else base
                cand = cand[:, ::-1] if flip_cols else cand
                score = _direction_agreement(cand, ref)
                if score > best_score:
                    best, best_score = cand.reshape(-1, 2), score
    return np.ascontiguousarray(best)


def _direction_agreement(a: np.ndarray, b: np.ndarray) -> float:
    def unit(v: np.ndarray) -> np.ndarray:
        return v / max(float(np.linalg.norm(v)), 1e-9)

    row_a, row_b = a[:, -1] - a[:, 0], b[:, -1] - b[:, 0]
    col_a, col_b = a[-1] - a[0], b[-1] - b[0]
    return float(np.dot(unit(row_a.mean(0)), unit(row_b.mean(0))) + np.dot(unit(col_a.mean(0)), unit(col_b.mean(0))))
