"""The thermal -> color map: SVD least squares with per-frame outlier rejection.

Two mapping models. The paper's: one affine ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]``, exact
for one depth; or a homography ``H`` (a board tilted against wide, differently placed lenses).
When the boards were seen at several depths, either holds at a reference depth and the
parallax of the cameras' baseline, linear in inverse depth, is added:
``[x_c, y_c] = M([x_t, y_t]) + s * (1 / Z - 1 / Z_ref)`` with ``Z`` the color-frame depth of the
point and ``s`` (px m) the parallax vector. Points are undistorted pixels when lenses are known.
Residuals are judged in thermal pixels (color corners mapped back), the coarser camera's, so a
limit means the same whatever the color camera's resolution.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from uwlpd.errors import CalibrationError
from uwlpd.meta.geometry import ThermalMap, project_points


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


def fit_homography(points_thermal: np.ndarray, points_color: np.ndarray) -> np.ndarray:
    """Least-squares 3x3 ``H`` (DLT by SVD, refined by Levenberg-Marquardt), ``H[2, 2] = 1``.

    Args:
        points_thermal, points_color: (N, 2) corresponding points, px, N >= 4, not collinear.
    """
    src = np.asarray(points_thermal, np.float64).reshape(-1, 1, 2)
    dst = np.asarray(points_color, np.float64).reshape(-1, 1, 2)
    if len(src) < 4:
        raise CalibrationError("a homography needs at least 4 corner points")
    h, _ = cv2.findHomography(src, dst, 0)
    if h is None or not np.all(np.isfinite(h)):
        raise CalibrationError("the corner points are degenerate (collinear); cannot fit a homography")
    return np.asarray(h / h[2, 2], np.float64)


def fit_homography_parallax(points_thermal: np.ndarray, points_color: np.ndarray, inverse_depth: np.ndarray,
                            reference_depth_m: float, iterations: int = 20) -> ThermalMap:
    """Homography at ``reference_depth_m`` plus parallax, by alternating the two least-squares fits."""
    pt = np.asarray(points_thermal, np.float64)
    pc = np.asarray(points_color, np.float64)
    w = np.asarray(inverse_depth, np.float64) - 1.0 / reference_depth_m
    parallax = np.zeros(2)
    h = fit_homography(pt, pc)
    for _ in range(max(iterations, 1)):
        h = fit_homography(pt, pc - np.outer(w, parallax))
        residual = pc - project_points(h, pt)
        parallax = np.linalg.lstsq(w[:, None], residual, rcond=None)[0][0]
    best_affine = fit_affine(pt, pc - np.outer(w, parallax))
    return ThermalMap(best_affine, parallax, float(reference_depth_m), h)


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
class MapFit:
    """A map fitted over frames, the frames it kept and dropped, and its errors.

    Attributes:
        rmse_px, frame_rmse_px: color px. rmse_thermal_px, frame_rmse_thermal_px: thermal px
            (every frame, used or not).
    """

    map: ThermalMap
    rmse_px: float
    frame_rmse_px: dict[str, float]
    rmse_thermal_px: float
    frame_rmse_thermal_px: dict[str, float]
    used: list[str]
    rejected: list[str]

    @property
    def affine(self) -> np.ndarray:
        """The (2, 3) affine (at the reference depth when parallax was fitted)."""
        return self.map.affine


Frame = tuple[np.ndarray, np.ndarray]
"""(points_thermal (N, 2), points_color (N, 2)) of one view."""


def fit_frames(
    frames: Mapping[str, Frame], *, mapping: str = "affine", reject_factor: float = 3.0,
    reject_floor_px: float = 1.0, inverse_depth: Mapping[str, np.ndarray] | None = None,
) -> MapFit:
    """Fit one map over all frames, dropping frames whose RMSE is an outlier, then refit.

    A frame is an outlier when its RMSE in thermal px exceeds
    ``max(reject_factor * median, reject_floor_px)``; rejection repeats until no frame is
    dropped, keeping at least half of the frames.

    Args:
        frames: frame name -> (points_thermal (N, 2), points_color (N, 2)).
        mapping: ``"affine"`` or ``"homography"``.
        inverse_depth: frame name -> (N,) inverse depths of its color corners, 1/m, for every
            frame; with it the parallax is fitted too (the reference depth is the median depth
            of the corners used).
    """
    used = list(frames)
    rejected: list[str] = []

    def depth(name: str) -> np.ndarray | None:
        return None if inverse_depth is None else inverse_depth[name]

    def errors(fitted: ThermalMap, name: str) -> tuple[np.ndarray, np.ndarray]:
        pt, pc = frames[name]
        return fitted.to_color(pt, depth(name)) - pc, fitted.to_thermal(pc, depth(name)) - pt

    while True:
        fitted = _fit_over(frames, used, inverse_depth, mapping)
        residuals = {name: errors(fitted, name) for name in frames}
        thermal = {name: _rms(r[1]) for name, r in residuals.items()}
        limit = max(reject_factor * float(np.median([thermal[n] for n in used])), reject_floor_px)
        worst = [n for n in used if thermal[n] > limit]
        if not worst or len(used) - len(worst) < max(1, (len(frames) + 1) // 2):
            break
        used = [n for n in used if n not in worst]
        rejected += worst
    color = {name: _rms(r[0]) for name, r in residuals.items()}
    return MapFit(fitted, _rms(np.concatenate([residuals[n][0] for n in used])), color,
                  _rms(np.concatenate([residuals[n][1] for n in used])), thermal, used, rejected)


def _fit_over(frames: Mapping[str, Frame], names: list[str], inverse_depth: Mapping[str, np.ndarray] | None,
              mapping: str) -> ThermalMap:
    pt = np.concatenate([frames[n][0] for n in names])
    pc = np.concatenate([frames[n][1] for n in names])
    if inverse_depth is None:
        if mapping == "homography":
            return ThermalMap(fit_affine(pt, pc), homography=fit_homography(pt, pc))
        return ThermalMap(fit_affine(pt, pc))
    w = np.concatenate([inverse_depth[n] for n in names])
    reference = float(1.0 / np.median(w))
    if mapping == "homography":
        return fit_homography_parallax(pt, pc, w, reference)
    return fit_parallax(pt, pc, w, reference)


def views_spread_px(frames: Mapping[str, Frame], mapping: str = "affine") -> tuple[float, str, str]:
    """How far apart views fitted alone put the board, thermal px: the largest RMS distance, over
    pairs of views, between where the two views' own maps send one view's color corners back
    into the thermal image. Returns ``(distance, view_a, view_b)``; 0 with one view."""
    own = {name: _fit_over(frames, [name], None, mapping) for name in frames}
    best = (0.0, "", "")
    for a in frames:
        pc = frames[a][1]
        here = own[a].to_thermal(pc)
        for b in frames:
            if b != a:
                distance = _rms(own[b].to_thermal(pc) - here)
                best = max(best, (distance, a, b))
    return best
