"""Pinhole cameras of the synthetic rig: the RGB-D color camera and the thermal camera beside it.

World frame: metres, z up, the table top is the plane ``z = 0`` and the target container stands at
the origin. Camera frames follow OpenCV (x right, y down, z forward). Ray directions are stored
with a camera-frame z component of 1, so the ray parameter of a hit *is* its z-depth in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uwlpd.meta import CameraModel

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]

COLOR_SIZE = (640, 480)
"""Full color/depth resolution (width, height), px."""
THERMAL_SIZE = (640, 512)
"""Full thermal resolution (width, height), px."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera placed in the world.

    Attributes:
        model: intrinsics (pixels).
        rotation: (3, 3) camera-to-world rotation; columns are the camera axes in world coordinates.
        position_m: (3,) camera centre in the world, metres.
    """

    model: CameraModel
    rotation: F64
    position_m: F64
    _dirs: F32 = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        m = self.model
        u, v = np.meshgrid(np.arange(m.width, dtype=np.float64), np.arange(m.height, dtype=np.float64))
        cam = np.stack([(u - m.cx) / m.fx, (v - m.cy) / m.fy, np.ones_like(u)], axis=-1)
        world = (cam @ self.rotation.T).astype(np.float32)
        object.__setattr__(self, "_dirs", np.ascontiguousarray(np.moveaxis(world, -1, 0)))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height), px."""
        return self.model.width, self.model.height

    @property
    def dirs(self) -> F32:
        """(H, W, 3) float32 world ray directions with unit camera-frame z (depth) component."""
        return np.moveaxis(self._dirs, 0, -1)

    def rays(self, rows: slice, cols: slice) -> F32:
        """(N, 3) ray directions of a pixel box, row-major; each component is contiguous in memory."""
        return np.asarray(self._dirs[:, rows, cols].reshape(3, -1).T)

    @property
    def K(self) -> F64:
        """(3, 3) intrinsic matrix."""
        m = self.model
        return np.array([[m.fx, 0.0, m.cx], [0.0, m.fy, m.cy], [0.0, 0.0, 1.0]])

    @property
    def pose(self) -> F64:
        """(4, 4) camera-to-world transform."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.position_m
        return out

    def to_camera(self, points_m: F64) -> F64:
        """World points (..., 3) → camera-frame points (..., 3), metres."""
        return np.asarray((points_m - self.position_m) @ self.rotation)

    def project(self, points_m: F64) -> tuple[F64, F64]:
        """World points (..., 3) → (pixels (..., 2) as (x, y), depth (...) metres)."""
        pc = self.to_camera(points_m)
        z = pc[..., 2]
        safe = np.where(np.abs(z) < 1e-9, 1e-9, z)
        m = self.model
        px = np.stack([m.fx * pc[..., 0] / safe + m.cx, m.fy * pc[..., 1] / safe + m.cy], axis=-1)
        return px, z

    def roi(self, points_m: F64, pad_m: float) -> tuple[slice, slice] | None:
        """Pixel box (rows, cols) that holds the projection of ``points_m`` grown by ``pad_m``.

        Returns ``None`` when the box is empty or the points lie behind the camera.
        """
        px, z = self.project(points_m.reshape(-1, 3))
        if np.any(z <= 0.05):
            return None
        pad_px = self.model.fx * pad_m / float(z.min()) + 2.0
        x0 = max(int(np.floor(px[:, 0].min() - pad_px)), 0)
        x1 = min(int(np.ceil(px[:, 0].max() + pad_px)) + 1, self.model.width)
        y0 = max(int(np.floor(px[:, 1].min() - pad_px)), 0)
        y1 = min(int(np.ceil(px[:, 1].max() + pad_px)) + 1, self.model.height)
        if x0 >= x1 or y0 >= y1:
            return None
        return slice(y0, y1), slice(x0, x1)


def look_at(position_m: F64, target_m: F64, roll_deg: float = 0.0) -> F64:
    """Camera-to-world rotation of a camera at ``position_m`` looking at ``target_m`` (z up).

    Args:
        position_m: (3,) camera centre.
        target_m: (3,) point on the optical axis.
        roll_deg: rotation about the optical axis, degrees.

    Returns:
        (3, 3) rotation whose columns are the camera x, y, z axes in the world.
    """
    z = target_m - position_m
    z = z / np.linalg.norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    rot = np.stack([x, y, z], axis=1)
    return rot @ roll_matrix(roll_deg)


def roll_matrix(roll_deg: float) -> F64:
    """(3, 3) rotation about the camera z axis by ``roll_deg`` degrees."""
    a = np.deg2rad(roll_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pinhole(width: int, height: int, hfov_deg: float, center_shift_px: tuple[float, float]) -> CameraModel:
    """A distortion-free :class:`CameraModel` with square pixels and horizontal FOV ``hfov_deg``."""
    f = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
    return CameraModel(
        width=width,
        height=height,
        fx=float(f),
        fy=float(f),
        cx=(width - 1) / 2.0 + center_shift_px[0],
        cy=(height - 1) / 2.0 + center_shift_px[1],
    )


@dataclass(frozen=True)
class Rig:
    """The two cameras: color (with depth registered to it) and thermal."""

    color: Camera
    thermal: Camera

    @property
    def baseline_m(self) -> F64:
        """(3,) thermal camera centre in the color camera frame, metres."""
        return self.color.to_camera(self.thermal.position_m)

    @property
    def parallax_px_m(self) -> F64:
        """(2,) parallax vector ``s``, color px m: the affine at depth ``Z`` is the affine at
        infinity plus ``s / Z`` in its last column."""
        return np.asarray((self.color.K @ self.baseline_m)[:2], dtype=np.float64)

    def affine_at_depth(self, depth_m: float) -> F64:
        """The exact thermal→color map for points at color-frame depth ``depth_m``.

        The optical axes are parallel (the thermal camera is only rolled about its axis), so for a
        fronto-parallel plane the map is exactly affine; at any other depth it is off by the
        parallax ``f * b / Z``.

        Returns:
            (2, 3) float64 ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]``.
        """
        rel = self.color.rotation.T @ self.thermal.rotation
        m = self.color.K @ rel @ np.linalg.inv(self.thermal.K)
        m = m / m[2, 2]
        shift = self.parallax_px_m / depth_m
        out: F64 = np.array(m[:2], dtype=np.float64)
        out[:, 2] += shift
        return out


def rig_truth(rig: Rig, depth_m: float) -> dict[str, Any]:
    """The :class:`~uwlpd.synth.truth.Truth` fields a rig determines, with its affine at ``depth_m``."""
    return {
        "color_K": rig.color.K, "thermal_K": rig.thermal.K, "color_pose": rig.color.pose,
        "thermal_pose": rig.thermal.pose, "affine_thermal_to_color": rig.affine_at_depth(depth_m),
        "affine_depth_m": depth_m, "parallax_px_m": rig.parallax_px_m,
    }


def make_rig(scale: float = 1.0, baseline_m: tuple[float, float] = (0.005, -0.02)) -> Rig:
    """The default rig: color camera 0.46 m above the table, 0.52 m in front of the target.

    Args:
        scale: image size factor (1.0 = 640x480 color, 640x512 thermal); intrinsics scale with it.
        baseline_m: thermal centre offset (x right, y down) in the color camera frame, metres;
            the default puts it 2 cm above and 5 mm right of the color sensor.
    """
    cw, ch = (max(8, round(s * scale)) for s in COLOR_SIZE)
    tw, th = (max(8, round(s * scale)) for s in THERMAL_SIZE)
    position = np.array([0.0, -0.52, 0.46])
    aim = np.array([0.0, 0.0, 0.09])
    color_rot = look_at(position, aim)
    color = Camera(pinhole(cw, ch, 58.0, (0.0, 0.0)), color_rot, position)
    offset = color_rot @ np.array([baseline_m[0], baseline_m[1], 0.0])
    thermal_rot = color_rot @ roll_matrix(1.2)
    thermal = Camera(pinhole(tw, th, 50.0, (4.0 * scale, -3.0 * scale)), thermal_rot, position + offset)
    return Rig(color=color, thermal=thermal)
