"""Step 4: the table plane (Open3D RANSAC, once per trial) and the target container on it.

Liquid pixels lying on the table plane are dropped (a spill soaked into the towel is warm but
no longer liquid), except inside the target container and in the band of its columns above
its lip in the image, where the falling stream crosses pixels whose depth shows the table
behind it.
"""

from __future__ import annotations

import warnings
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
    w = depth_mm.shape[1]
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
    stride = params.cluster_stride_px
    points, _ = backproject(depth_mm[::stride, ::stride], _strided(camera, stride))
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


@dataclass(frozen=True)
class Target:
    """The target container in one image.

    Attributes:
        box: ``(x0, y0, x1, y1)`` image box of its points, px.
        keep: (H, W) bool, where liquid stays even on the table plane: the container's convex
            hull (its inside may read as table depth) and the band of its columns above it (the
            falling stream), both widened by ``lip_margin_px``.
    """

    box: tuple[int, int, int, int]
    keep: np.ndarray


def find_target(depth_mm: np.ndarray, camera: CameraModel, plane: np.ndarray,
                params: GroundTruthParams) -> Target | None:
    """The target container: the largest object cluster above the plane whose lowest point
    touches it (the source is held in the air), with the touching clusters that overlap it.

    Clustered on every ``cluster_stride_px``-th pixel; points higher than
    ``container_max_height_m`` (the wall, people) are left out.
    """
    stride = params.cluster_stride_px
    sub = depth_mm[::stride, ::stride]
    h = np.nan_to_num(height_above_plane(sub, _strided(camera, stride), plane), nan=-1.0)
    above = (h > params.container_min_height_m) & (h < params.container_max_height_m)
    if above.sum() < params.cluster_min_points:
        return None
    points, pixels = backproject(np.where(above, sub, 0).astype(np.uint16), _strided(camera, stride))
    labels = _cluster(points, params)
    heights = h.reshape(-1)[pixels]
    clusters = []
    for label in np.unique(labels[labels >= 0]):
        members = pixels[labels == label]
        if heights[labels == label].min() <= params.container_contact_m + params.container_min_height_m:
            v, u = np.divmod(members, sub.shape[1])
            clusters.append((u * stride, v * stride))
    if not clusters:
        return None
    clusters.sort(key=lambda c: -len(c[0]))
    us, vs = [clusters[0][0]], [clusters[0][1]]
    box = _box(us[0], vs[0])
    for u, v in clusters[1:]:
        if _overlaps(box, _box(u, v), params.lip_margin_px):
            us.append(u)
            vs.append(v)
    u_all, v_all = np.concatenate(us), np.concatenate(vs)
    return Target(_box(u_all, v_all), _keep_mask(u_all, v_all, depth_mm.shape, params.lip_margin_px))


def _box(u: np.ndarray, v: np.ndarray) -> tuple[int, int, int, int]:
    return int(u.min()), int(v.min()), int(u.max()), int(v.max())


def _overlaps(a: tuple[int, int, int, int], b: tuple[int, int, int, int], margin: int) -> bool:
    return not (b[0] > a[2] + margin or b[2] < a[0] - margin or b[1] > a[3] + margin or b[3] < a[1] - margin)


def _keep_mask(u: np.ndarray, v: np.ndarray, shape: tuple[int, ...], margin: int) -> np.ndarray:
    """Convex hull of the container's pixels, filled, plus the band above it, widened by ``margin``."""
    import cv2

    mask = np.zeros(shape[-2:], np.uint8)
    hull = cv2.convexHull(np.stack([u, v], axis=1).astype(np.int32))
    cv2.fillConvexPoly(mask, hull, 1)
    x0, y0, x1, _ = _box(u, v)
    rows_top = int(np.argmax(mask.any(axis=1)))
    mask[: rows_top + 1, x0:x1 + 1] = 1
    if margin > 0:
        mask = np.asarray(cv2.dilate(mask, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8)), np.uint8)
    del y0
    return mask.astype(bool)


def _strided(camera: CameraModel, stride: int) -> CameraModel:
    """Intrinsics of the image subsampled by ``stride`` (pixel ``i`` of it is ``i * stride``)."""
    if stride == 1:
        return camera
    return camera.model_copy(update={"fx": camera.fx / stride, "fy": camera.fy / stride,
                                     "cx": camera.cx / stride, "cy": camera.cy / stride})


def _cluster(points: np.ndarray, params: GroundTruthParams) -> np.ndarray:
    """DBSCAN labels (N,) of points, computed on a voxel grid and mapped back to every point."""
    o3d = require("open3d", "core")
    cells = np.floor(points / params.cluster_voxel_m).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[first]))  # type: ignore[attr-defined]
    labels = np.asarray(cloud.cluster_dbscan(eps=params.cluster_eps_m, min_points=params.cluster_min_points))
    return labels[inverse]


def median_depth(frames: np.ndarray) -> np.ndarray:
    """(H, W) uint16: per-pixel median of the readings of a few frames, ignoring 0 (no reading)."""
    data = np.where(frames > 0, frames.astype(np.float32), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # pixels with no reading in any frame
        med = np.nanmedian(data, axis=0)
    return np.asarray(np.nan_to_num(med, nan=0.0), np.uint16)


def drop_table(liquid: np.ndarray, depth_mm: np.ndarray, camera: CameraModel, plane: np.ndarray,
               target: Target | None, params: GroundTruthParams) -> None:
    """Clear, in place, the liquid pixels of one frame that lie on the table plane.

    Pixels in the target's ``keep`` region stay. Only the liquid pixels are back-projected.
    """
    flat = liquid.reshape(-1)
    idx = np.flatnonzero(flat)
    if idx.size == 0:
        return
    w = liquid.shape[1]
    v, u = np.divmod(idx, w)
    z = depth_mm.reshape(-1)[idx].astype(np.float64) / 1000.0
    n = plane
    height = z * (n[0] * (u - camera.cx) / camera.fx + n[1] * (v - camera.cy) / camera.fy + n[2]) + n[3]
    table = (z > 0) & (np.abs(height) <= params.table_tolerance_m)
    if target is not None:
        table &= ~target.keep[v, u]
    flat[idx[table]] = False


def on_table(height_m: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Pixels whose point lies within ``tolerance_m`` of the plane (no depth: not table)."""
    return np.asarray(np.abs(np.nan_to_num(height_m, nan=np.inf)) <= tolerance_m)
