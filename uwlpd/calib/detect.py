"""Checkerboard corners in color and thermal images, in corresponding order."""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.meta.calibration import BoardSpec

_FIND_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.01)


def to_gray_u8(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8 gray from an RGB uint8 image or a gray uint8 image."""
    if image.ndim == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    return image.astype(np.uint8, copy=False)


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


def find_corners(gray: np.ndarray, board: BoardSpec) -> np.ndarray | None:
    """Sub-pixel inner corners of ``board`` in an 8-bit gray image, (N, 2) float32, or ``None``.

    Uses ``CALIB_CB_FAST_CHECK`` so a frame without a board costs ~10 ms instead of ~230 ms.
    """
    found, corners = cv2.findChessboardCorners(gray, (board.cols, board.rows), flags=_FIND_FLAGS)
    if not found or corners is None:
        return None
    win = max(3, min(11, int(min(gray.shape) / 60)))
    refined = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), _SUBPIX)
    return np.asarray(refined, dtype=np.float32).reshape(-1, 2)


def orient_like(points: np.ndarray, reference: np.ndarray, board: BoardSpec) -> np.ndarray:
    """Reorder ``points`` so that its corners correspond to ``reference``'s.

    The detector may start a grid at any corner; the two cameras look at the scene from
    nearly the same side, so the grid's row and column directions must point the same way in
    both images. Among the four orderings of the grid (as found, reversed rows, reversed
    columns, both), the one whose row and column directions agree best with the reference is
    chosen.
    """
    grid = points.reshape(board.rows, board.cols, 2)
    ref = reference.reshape(board.rows, board.cols, 2)
    best, best_score = points, -np.inf
    for flip_rows in (False, True):
        for flip_cols in (False, True):
            cand = grid[::-1] if flip_rows else grid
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
