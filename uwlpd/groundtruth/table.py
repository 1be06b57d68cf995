"""Step 4: the table plane (Open3D RANSAC, once per trial) and the target container on it.

Liquid pixels lying on the table plane are dropped (a spill soaked into the towel is warm but
no longer liquid), except inside the target container and in the band of its columns above
its lip in the image, where the falling stream crosses pixels whose depth shows the table
behind it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uwlpd.errors import GroundTruthError, require
from uwlpd.groundtruth.params import GroundTruthParams
from uwlpd.meta.trial import CameraModel


@dataclass(frozen=True)
class PlaneFit:
    """A fitted table plane ``n . p + d = 0`` (``n`` unit, pointing towards the camera).

    Attributes:
        plane: (4,) float64 ``[nx, ny, nz, d]`` in camera coordinates, m.
        inlier_fraction: fraction of the fitted cloud within the RANSAC distance.
        points: points fitted.
    """

    plane: np.ndarray
    inlier_fraction: float
    points: int


def backproject(depth_mm: np.ndarray, camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame points of the pixels with a depth reading.

    Args:
        depth_mm: (H, W) uint16, 0 = no reading. camera: color intrinsics (depth is registered).

    Returns:
        ``(points, pixels)``: (N, 3) float64 metres (x right, y down, z forward) and (N,) flat
        pixel indices.
    """
    h, w = depth_mm.shape
    flat = depth_mm.reshape(-1)
    idx = np.flatnonzero(flat)
    z = flat[idx].astype(np.float64) / 1000.0
    v, u = np.divmod(idx, w)
    x = (u - camera.cx) * z / camera.fx
    y = (v - camera.cy) * z / camera.fy
    return np.stack([x, y, z], axis=1), idx


def _voxel_cloud(points: np.ndarray, voxel_m: float) -> object:
    o3d = require("open3d", "core")
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))  # type: ignore[attr-defined]
    return cloud.voxel_down_sample(voxel_m)


def fit_table_plane(depth_mm: np.ndarray, camera: CameraModel, params: GroundTruthParams,
                    where: str = "trial", seed: int = 0) -> PlaneFit:
    """Fit the dominant plane of a depth frame with Open3D ``segment_plane`` and check it.

    Raises:
        GroundTruthError: too few points, or a plane with fewer inliers than
            ``min_plane_inliers`` (no table in view).
    """
    o3d = require("open3d", "core")
    points, _ = backproject(depth_mm, camera)
    if len(points) < 100:
        raise GroundTruthError(f"{where}: only {len(points)} pixels have depth; cannot fit the table plane")
    cloud = _voxel_cloud(points, params.plane_voxel_m)
    o3d.utility.random.seed(seed)  # type: ignore[attr-defined]
    model, inliers = cloud.segment_plane(  # type: ignore[attr-defined]
        distance_threshold=params.plane_distance_m, ransac_n=3, num_iterations=params.plane_iterations
    )
    n_points = len(cloud.points)  # type: ignore[attr-defined]
    fraction = len(inliers) / max(n_points, 1)
    if fraction < params.min_plane_inliers:
        raise GroundTruthError(
            f"{where}: the best plane holds {fraction:.0%} of the depth points, below min_plane_inliers "
            f"{params.min_plane_inliers:.0%}; is the table in view?"
        )
    plane = np.asarray(model, dtype=np.float64)
    plane /= np.linalg.norm(plane[:3])
    if plane[3] < 0:  # the camera (origin) is on the positive side
        plane = -plane
    return PlaneFit(plane, float(fraction), int(n_points))


def height_above_plane(depth_mm: np.ndarray, camera: CameraModel, plane: np.ndarray) -> np.ndarray:
    """(H, W) float32 signed distance of each pixel's point from the plane towards the camera, m.

    NaN where there is no depth reading.
    """
    h, w = depth_mm.shape[-2:]
    z = depth_mm.astype(np.float32) / np.float32(1000.0)
    u = (np.arange(w, dtype=np.float32) - np.float32(camera.cx)) / np.float32(camera.fx)
    v = (np.arange(h, dtype=np.float32) - np.float32(camera.cy)) / np.float32(camera.fy)
    n = plane.astype(np.float32)
    dist = z * (n[0] * u[None, :] + n[1] * v[:, None] + n[2]) + n[3]
    return np.where(depth_mm > 0, dist, np.float32(np.nan))


def find_target(depth_mm: np.ndarray, camera: CameraModel, plane: np.ndarray,
                params: GroundTruthParams) -> tuple[int, int, int, int] | None:
    """Image box ``(x0, y0, x1, y1)`` of the target container: the largest object cluster
    above the plane whose lowest point touches it (the source is held in the air).
    """
    height = height_above_plane(depth_mm, camera, plane)
    above = np.nan_to_num(height, nan=0.0) > params.container_min_height_m
    if above.sum() < params.cluster_min_points:
        return None
    points, pixels = backproject(np.where(above, depth_mm, 0).astype(np.uint16), camera)
    labels = _cluster(points, params)
    best, best_size = None, 0
    heights = height.reshape(-1)[pixels]
    for label in np.unique(labels[labels >= 0]):
        members = labels == label
        if heights[members].min() <= params.container_contact_m + params.container_min_height_m and members.sum() > best_size:
            best, best_size = pixels[members], int(members.sum())
    if best is None:
        return None
    v, u = np.divmod(best, depth_mm.shape[1])
    return int(u.min()), int(v.min()), int(u.max()), int(v.max())


def _cluster(points: np.ndarray, params: GroundTruthParams) -> np.ndarray:
    """DBSCAN labels (N,) of points, computed on a voxel grid and mapped back to every point."""
    o3d = require("open3d", "core")
    keys = np.floor(points / params.plane_voxel_m).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    centres = points[first]
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(centres))  # type: ignore[attr-defined]
    labels = np.asarray(cloud.cluster_dbscan(eps=params.cluster_eps_m, min_points=params.cluster_min_points))  # type: ignore[attr-defined]
    return labels[inverse.reshape(-1)]


def keep_region(box: tuple[int, int, int, int] | None, shape: tuple[int, int], margin_px: int) -> np.ndarray:
    """(H, W) bool: where liquid is kept even on the table plane.

    The target container itself (its inside may read as table depth) and the band of its
    columns above its lip, where the falling stream is; both widened by ``margin_px``.
    """
    band = np.zeros(shape, bool)
    if box is not None:
        x0, _, x1, y1 = box
        band[: y1 + margin_px + 1, max(x0 - margin_px, 0): x1 + margin_px + 1] = True
    return band


def on_table(height_m: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Pixels whose point lies within ``tolerance_m`` of the plane (no depth: not table)."""
    return np.abs(np.nan_to_num(height_m, nan=np.inf)) <= tolerance_m
