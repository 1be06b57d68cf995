"""The thermal -> color map: SVD least squares with per-frame outlier rejection.

Two models. The paper's: one affine ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]``, exact for one
depth. And, when the boards were seen at several depths, the same affine at a reference depth
plus the parallax of the cameras' baseline, which is linear in inverse depth:
``[x_c, y_c] = T @ [x_t, y_t, 1] + s * (1 / Z - 1 / Z_ref)`` with ``Z`` the color-frame depth of
the point and ``s`` (px m) the parallax vector.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from uwlpd.errors import CalibrationError
from uwlpd.meta.calibration import CalibrationMeta


@dataclass(frozen=True)
class ThermalMap:
    """Thermal pixels -> color pixels.

    Attributes:
        affine: (2, 3) ``T``, exact at ``reference_depth_m`` (or at the one depth of the boards).
        parallax: (2,) ``s``, color px m, or ``None`` when the depth dependence was not measured.
        reference_depth_m: depth where ``affine`` holds, m (``None`` with ``parallax`` ``None``).
    """

    affine: np.ndarray
    parallax: np.ndarray | None = None
    reference_depth_m: float | None = None

    def __post_init__(self) -> None:
        if (self.parallax is None) != (self.reference_depth_m is None):
            raise ValueError("a thermal map's parallax and reference depth are given together")
        if self.reference_depth_m is not None and not self.reference_depth_m > 0:
            raise ValueError(f"reference depth must be positive, got {self.reference_depth_m}")

    @classmethod
    def from_meta(cls, meta: CalibrationMeta) -> ThermalMap:
        """The map a calibration's metadata describes."""
        parallax = None if meta.parallax_px_m is None else np.asarray(meta.parallax_px_m, np.float64)
        return cls(np.asarray(meta.affine, np.float64), parallax, meta.reference_depth_m)

    def to_color(self, points_thermal: np.ndarray, inverse_depth: np.ndarray | None = None) -> np.ndarray:
        """Map (N, 2) thermal points; ``inverse_depth`` (N,) 1/m of each point's color-frame depth."""
        out = apply_affine(self.affine, points_thermal)
        if self.parallax is not None and inverse_depth is not None and self.reference_depth_m is not None:
            out += np.outer(np.asarray(inverse_depth, np.float64) - 1.0 / self.reference_depth_m, self.parallax)
        return out

    def affine_at(self, depth_m: float) -> np.ndarray:
        """The plain affine for points at color-frame depth ``depth_m``."""
        out = np.array(self.affine, dtype=np.float64)
        if self.parallax is not None and self.reference_depth_m is not None:
            out[:, 2] += self.parallax * (1.0 / depth_m - 1.0 / self.reference_depth_m)
        return out


def fit_affine(points_thermal: np.ndarray, points_color: np.ndarray) -> np.ndarray:
    """Least-squares 2x3 ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]``, solved by SVD.

    Args:
        points_thermal, points_color: (N, 2) corresponding points, px, N >= 3, not collinear.

    Returns:
        (2, 3) float64.
    """
    src = np.asarray(points_thermal, dtype=np.float64)
    return _solve(np.hstack([src, np.ones((len(src), 1))]), points_color)[:3].T.copy()


def fit_parallax(points_thermal: np.ndarray, points_color: np.ndarray, inverse_depth: np.ndarray,
                 reference_depth_m: float) -> ThermalMap:
    """Least-squares affine at ``reference_depth_m`` and parallax vector, solved by SVD.

    Args:
        points_thermal, points_color: (N, 2) corresponding points, px.
        inverse_depth: (N,) 1 / color-frame depth of each point, 1/m; it must vary.
    """
    src = np.asarray(points_thermal, dtype=np.float64)
    w = np.asarray(inverse_depth, dtype=np.float64)[:, None] - 1.0 / reference_depth_m
    solution = _solve(np.hstack([src, np.ones((len(src), 1)), w]), points_color)
    return ThermalMap(np.ascontiguousarray(solution[:3].T), solution[3].copy(), float(reference_depth_m))


def _solve(design: np.ndarray, points_color: np.ndarray) -> np.ndarray:
    """``X`` minimising ``|design @ X - points_color|`` by SVD; (columns, 2)."""
    dst = np.asarray(points_color, dtype=np.float64)
    u, s, vt = np.linalg.svd(design, full_matrices=False)
    if len(s) < design.shape[1] or s[-1] <= s[0] * 1e-10:
        raise CalibrationError("the corner points are degenerate (collinear); cannot fit an affine")
    return np.asarray(vt.T @ ((u.T @ dst) / s[:, None]))


def apply_affine(affine: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (N, 2) points with a 2x3 affine."""
    pts = np.asarray(points, dtype=np.float64)
    return np.asarray(pts @ affine[:, :2].T + affine[:, 2])


def rmse(affine: np.ndarray, points_thermal: np.ndarray, points_color: np.ndarray) -> float:
    """Root-mean-square distance, px, between mapped thermal points and color points."""
    return _rms(apply_affine(affine, points_thermal) - np.asarray(points_color, dtype=np.float64))


def _rms(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


@dataclass(frozen=True)
class AffineFit:
    """A map fitted over frames, the frames it kept and dropped, and its errors."""

    map: ThermalMap
    rmse_px: float
    frame_rmse_px: dict[str, float]
    used: list[str]
    rejected: list[str]

    @property
    def affine(self) -> np.ndarray:
        """The (2, 3) affine (at the reference depth when parallax was fitted)."""
        return self.map.affine


Frame = tuple[np.ndarray, np.ndarray]
"""(points_thermal (N, 2), points_color (N, 2)) of one view."""


def fit_frames(
    frames: Mapping[str, Frame], *, reject_factor: float = 3.0, reject_floor_px: float = 1.0,
    inverse_depth: Mapping[str, np.ndarray] | None = None,
) -> AffineFit:
    """Fit one map over all frames, dropping frames whose RMSE is an outlier, then refit.

    A frame is an outlier when its RMSE exceeds ``max(reject_factor * median, reject_floor_px)``;
    rejection repeats until no frame is dropped, keeping at least half of the frames.

    Args:
        frames: frame name -> (points_thermal (N, 2), points_color (N, 2)).
        inverse_depth: frame name -> (N,) inverse depths of its color corners, 1/m, for every
            frame; with it the parallax is fitted too (the reference depth is the median depth
            of the corners used).
    """
    used = list(frames)
    rejected: list[str] = []

    def errors(fitted: ThermalMap, name: str) -> np.ndarray:
        pt, pc = frames[name]
        return fitted.to_color(pt, None if inverse_depth is None else inverse_depth[name]) - pc

    while True:
        fitted = _fit_over(frames, used, inverse_depth)
        per_frame = {name: _rms(errors(fitted, name)) for name in frames}
        limit = max(reject_factor * float(np.median([per_frame[n] for n in used])), reject_floor_px)
        worst = [n for n in used if per_frame[n] > limit]
        if not worst or len(used) - len(worst) < max(1, (len(frames) + 1) // 2):
            break
        used = [n for n in used if n not in worst]
        rejected += worst
    return AffineFit(fitted, _rms(np.concatenate([errors(fitted, n) for n in used])), per_frame, used, rejected)


def _fit_over(frames: Mapping[str, Frame], names: list[str],
              inverse_depth: Mapping[str, np.ndarray] | None) -> ThermalMap:
    pt = np.concatenate([frames[n][0] for n in names])
    pc = np.concatenate([frames[n][1] for n in names])
    if inverse_depth is None:
        return ThermalMap(fit_affine(pt, pc))
    w = np.concatenate([inverse_depth[n] for n in names])
    return fit_parallax(pt, pc, w, float(1.0 / np.median(w)))
