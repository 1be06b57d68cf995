"""The thermal -> color affine: SVD least squares with per-frame outlier rejection."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uwlpd.errors import CalibrationError


def fit_affine(points_thermal: np.ndarray, points_color: np.ndarray) -> np.ndarray:
    """Least-squares 2x3 ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]``, solved by SVD.

    Args:
        points_thermal, points_color: (N, 2) corresponding points, px, N >= 3, not collinear.

    Returns:
        (2, 3) float64.
    """
    src = np.asarray(points_thermal, dtype=np.float64)
    dst = np.asarray(points_color, dtype=np.float64)
    design = np.hstack([src, np.ones((len(src), 1))])
    u, s, vt = np.linalg.svd(design, full_matrices=False)
    if len(s) < 3 or s[-1] <= s[0] * 1e-10:
        raise CalibrationError("the corner points are degenerate (collinear); cannot fit an affine")
    solution = vt.T @ ((u.T @ dst) / s[:, None])
    return np.ascontiguousarray(solution.T)


def apply_affine(affine: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (N, 2) points with a 2x3 affine."""
    pts = np.asarray(points, dtype=np.float64)
    return np.asarray(pts @ affine[:, :2].T + affine[:, 2])


def rmse(affine: np.ndarray, points_thermal: np.ndarray, points_color: np.ndarray) -> float:
    """Root-mean-square distance, px, between mapped thermal points and color points."""
    err = apply_affine(affine, points_thermal) - np.asarray(points_color, dtype=np.float64)
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


@dataclass(frozen=True)
class AffineFit:
    """An affine fitted over frames, the frames it kept and dropped, and its errors."""

    affine: np.ndarray
    rmse_px: float
    frame_rmse_px: dict[str, float]
    used: list[str]
    rejected: list[str]


def fit_frames(
    frames: Mapping[str, tuple[np.ndarray, np.ndarray]], *, reject_factor: float = 3.0,
    reject_floor_px: float = 1.0,
) -> AffineFit:
    """Fit one affine over all frames, dropping frames whose RMSE is an outlier, then refit.

    A frame is an outlier when its RMSE exceeds ``max(reject_factor * median, reject_floor_px)``;
    rejection repeats until no frame is dropped, keeping at least half of the frames.

    Args:
        frames: frame name -> (points_thermal (N, 2), points_color (N, 2)).
    """
    used = list(frames)
    rejected: list[str] = []
    while True:
        affine = _fit_over(frames, used)
        per_frame = {name: rmse(affine, *frames[name]) for name in frames}
        limit = max(reject_factor * float(np.median([per_frame[n] for n in used])), reject_floor_px)
        worst = [n for n in used if per_frame[n] > limit]
        if not worst or len(used) - len(worst) < max(1, (len(frames) + 1) // 2):
            break
        used = [n for n in used if n not in worst]
        rejected += worst
    pt = np.concatenate([frames[n][0] for n in used])
    pc = np.concatenate([frames[n][1] for n in used])
    return AffineFit(affine, rmse(affine, pt, pc), per_frame, used, rejected)


def _fit_over(frames: Mapping[str, tuple[np.ndarray, np.ndarray]], names: list[str]) -> np.ndarray:
    pt = np.concatenate([frames[n][0] for n in names])
    pc = np.concatenate([frames[n][1] for n in names])
    return fit_affine(pt, pc)
