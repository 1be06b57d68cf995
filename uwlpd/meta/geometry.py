"""The geometry a calibration's metadata implies: lens models and the thermal -> color map.

Both cameras' pixels may be distorted by their lenses. A calibration fits its map between the
*undistorted* pixels of the two cameras (each lens's own intrinsics, no new camera matrix), so
a raw thermal pixel reaches a raw color pixel as
``color_lens.distort(M(thermal_lens.undistort(p)) + s * (1/Z - 1/Z_ref))``, with ``M`` the affine
or homography and ``s`` the parallax. Without lenses and with an affine this is the paper's map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from uwlpd.meta.trial import CameraModel


@dataclass(frozen=True, eq=False)
class Lens:
    """A pinhole camera with OpenCV (plumb-bob / rational) distortion.

    Attributes:
        k: (3, 3) camera matrix, px. d: distortion coefficients ``k1, k2, p1, p2[, k3, ...]``.
    """

    k: np.ndarray
    d: np.ndarray

    @classmethod
    def from_model(cls, model: CameraModel) -> Lens:
        """The lens of a :class:`CameraModel`."""
        k = np.array([[model.fx, 0.0, model.cx], [0.0, model.fy, model.cy], [0.0, 0.0, 1.0]])
        return cls(k, np.asarray(model.distortion, np.float64))

    @property
    def distorted(self) -> bool:
        """Whether any distortion coefficient is non-zero."""
        return bool(self.d.size and np.any(self.d != 0))

    def undistort(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) raw pixels -> (N, 2) pixels of the same camera without its distortion."""
        pts = np.asarray(points, np.float64).reshape(-1, 1, 2)
        if not self.distorted or not len(pts):
            return pts.reshape(-1, 2).copy()
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)  # not the default 5 steps
        if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x spells the iterated variant so
            out = cv2.undistortPointsIter(pts, self.k, self.d, None, self.k, criteria)
        else:
            out = cv2.undistortPoints(pts, self.k, self.d, None, None, self.k, criteria)
        return np.asarray(out, np.float64).reshape(-1, 2)

    def fold_radius(self) -> float:
        """Normalized undistorted radius beyond which the radial polynomial turns back (barrel
        distortion): points further out would land again inside the image. ``inf`` if it never does."""
        k = np.zeros(3)
        radial = self.d[[i for i in (0, 1, 4) if i < self.d.size]]
        k[:radial.size] = radial
        r = np.linspace(0.0, 4.0, 4001)
        slope = 1 + 3 * k[0] * r**2 + 5 * k[1] * r**4 + 7 * k[2] * r**6  # d/dr of r (1 + k1 r^2 + ...)
        turning = np.flatnonzero(slope <= 0)
        return float(r[turning[0]]) if turning.size else float("inf")

    def distort(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) undistorted pixels -> (N, 2) raw pixels (where the lens puts them); NaN for points
        beyond the lens's fold radius, which it does not image."""
        pts = np.asarray(points, np.float64).reshape(-1, 2)
        if not self.distorted or not len(pts):
            return pts.copy()
        normalized = (pts - self.k[:2, 2]) / np.array([self.k[0, 0], self.k[1, 1]])
        rays = np.hstack([normalized, np.ones((len(pts), 1))])
        zero = np.zeros(3)
        out, _ = cv2.projectPoints(rays, zero, zero, self.k, self.d)
        out = np.asarray(out, np.float64).reshape(-1, 2)
        out[np.hypot(normalized[:, 0], normalized[:, 1]) > self.fold_radius()] = np.nan  # no image there
        return out


OUTSIDE_PX = -1.0e6
"""Where a sample grid points for color pixels the thermal lens does not image: outside any image."""


def project_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, 2) points mapped by a 3x3 homography (or an affine as one)."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    mapped = pts @ matrix[:, :2].T + matrix[:, 2]
    return np.asarray(mapped[:, :2] / mapped[:, 2:3])


def as_matrix(affine_or_homography: np.ndarray) -> np.ndarray:
    """(3, 3) float64 from a 2x3 affine or a 3x3 homography."""
    m = np.asarray(affine_or_homography, np.float64)
    return m.copy() if m.shape == (3, 3) else np.vstack([m, [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class ThermalMap:
    """Thermal pixels -> color pixels.

    Attributes:
        affine: (2, 3) ``T``, exact at ``reference_depth_m`` (or at the one depth of the boards);
            with a homography, the best affine, kept for readers that know no other model.
        parallax: (2,) ``s``, color px m, or ``None`` when the depth dependence was not measured.
        reference_depth_m: depth where the map is exact, m (``None`` with ``parallax`` ``None``).
        homography: (3, 3) thermal -> color, used instead of ``affine`` when set.
        thermal_lens, color_lens: the cameras' lenses when known; the map then holds between
            undistorted pixels.
    """

    affine: np.ndarray
    parallax: np.ndarray | None = None
    reference_depth_m: float | None = None
    homography: np.ndarray | None = None
    thermal_lens: Lens | None = None
    color_lens: Lens | None = None
    _grids: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if (self.parallax is None) != (self.reference_depth_m is None):
            raise ValueError("a thermal map's parallax and reference depth are given together")
        if self.reference_depth_m is not None and not self.reference_depth_m > 0:
            raise ValueError(f"reference depth must be positive, got {self.reference_depth_m}")

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3): the homography, or the affine as one."""
        return as_matrix(self.homography if self.homography is not None else self.affine)

    @property
    def is_affine(self) -> bool:
        """Whether the map is one affine of raw pixels (no homography, no distorted lens)."""
        lenses = (self.thermal_lens, self.color_lens)
        return self.homography is None and not any(lens is not None and lens.distorted for lens in lenses)

    def _shift(self, inverse_depth: np.ndarray | None, n: int) -> np.ndarray:
        if self.parallax is None or inverse_depth is None or self.reference_depth_m is None:
            return np.zeros((n, 2))
        w = np.broadcast_to(np.asarray(inverse_depth, np.float64), (n,)) - 1.0 / self.reference_depth_m
        return np.outer(w, self.parallax)

    def to_color(self, points_thermal: np.ndarray, inverse_depth: np.ndarray | None = None) -> np.ndarray:
        """Map (N, 2) raw thermal points; ``inverse_depth`` (N,) 1/m of each point's color-frame depth."""
        pts = np.asarray(points_thermal, np.float64).reshape(-1, 2)
        if self.thermal_lens is not None:
            pts = self.thermal_lens.undistort(pts)
        out = project_points(self.matrix, pts) + self._shift(inverse_depth, len(pts))
        return self.color_lens.distort(out) if self.color_lens is not None else out

    def to_thermal(self, points_color: np.ndarray, inverse_depth: np.ndarray | None = None) -> np.ndarray:
        """Map (N, 2) raw color points back to raw thermal pixels (the inverse of :meth:`to_color`)."""
        pts = np.asarray(points_color, np.float64).reshape(-1, 2)
        if self.color_lens is not None:
            pts = self.color_lens.undistort(pts)
        out = project_points(np.linalg.inv(self.matrix), pts - self._shift(inverse_depth, len(pts)))
        return self.thermal_lens.distort(out) if self.thermal_lens is not None else out

    def affine_at(self, depth_m: float) -> np.ndarray:
        """The plain affine for points at color-frame depth ``depth_m``."""
        out = np.array(self.affine, dtype=np.float64)
        if self.parallax is not None and self.reference_depth_m is not None:
            out[:, 2] += self.parallax * (1.0 / depth_m - 1.0 / self.reference_depth_m)
        return out

    def sample_grid(self, color_size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) float32 ``map_x, map_y``: the raw thermal pixel each raw color pixel samples at the
        reference depth, for ``cv2.remap``. Computed once per size."""
        if color_size not in self._grids:
            width, height = color_size
            v, u = np.mgrid[0:height, 0:width].astype(np.float64)
            pts = np.nan_to_num(self.to_thermal(np.stack([u.ravel(), v.ravel()], 1)), nan=OUTSIDE_PX)
            grid = pts.reshape(height, width, 2).astype(np.float32)
            self._grids[color_size] = (np.ascontiguousarray(grid[..., 0]), np.ascontiguousarray(grid[..., 1]))
        return self._grids[color_size]

    def sample_points(self, u: np.ndarray, v: np.ndarray, inverse_depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw thermal pixels (float32 ``map_x, map_y``, shaped like ``inverse_depth``) sampled by the
        color pixels ``(u, v)`` (broadcastable) at their inverse depths (1/m)."""
        shape = np.broadcast_shapes(np.shape(u), np.shape(v), np.shape(inverse_depth))
        uu, vv = np.broadcast_to(u, shape).ravel(), np.broadcast_to(v, shape).ravel()
        pts = self.to_thermal(np.stack([uu, vv], 1), np.broadcast_to(inverse_depth, shape).ravel())
        pts = np.nan_to_num(pts, nan=OUTSIDE_PX)
        return pts[:, 0].reshape(shape).astype(np.float32), pts[:, 1].reshape(shape).astype(np.float32)


def lens_or_none(model: CameraModel | None) -> Lens | None:
    """The :class:`Lens` of a camera model, ``None`` without one."""
    return None if model is None else Lens.from_model(model)

