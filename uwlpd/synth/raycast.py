"""Vectorised ray casting of the few shapes the synthetic scenes are made of.

Every function takes one ray origin ``origin_m`` (3,) shared by all rays and directions ``dirs``
(N, 3) whose camera-frame z component is 1, and returns the ray parameter of the first hit, which
is then the hit's z-depth in metres (``inf`` where the ray misses), plus the unit world normal
(N, 3) at the hit where shading needs it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
B = NDArray[np.bool_]

INF = np.float32(np.inf)


def rowdot(a: F32, v: F32 | F64) -> F32:
    """Row-wise dot products (N,) of ``a`` (N, 3) with ``v`` (3,).

    Written out instead of ``a @ v``: BLAS would start worker threads for these tall, thin
    products, and on a 2-core machine their spinning costs more than the product itself.
    """
    return np.asarray(a[:, 0] * float(v[0]) + a[:, 1] * float(v[1]) + a[:, 2] * float(v[2]), np.float32)


def rowmat(a: F32, m: F32 | F64) -> F32:
    """``a @ m`` for ``a`` (N, 3) and ``m`` (3, k), without BLAS (see :func:`rowdot`)."""
    return np.stack([rowdot(a, m[:, j]) for j in range(m.shape[1])], axis=1)


def plane_z(origin_m: F64, dirs: F32, height_m: float) -> F32:
    """Hits of the horizontal plane ``z = height_m`` (N,), ``inf`` where parallel or behind."""
    dz = dirs[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (height_m - origin_m[2]) / dz
    return np.where(t > 0, t, INF).astype(np.float32)


def plane_y(origin_m: F64, dirs: F32, y_m: float) -> F32:
    """Hits of the vertical plane ``y = y_m`` (N,), ``inf`` where parallel or behind."""
    dy = dirs[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (y_m - origin_m[1]) / dy
    return np.where(t > 0, t, INF).astype(np.float32)


def ellipsoid(origin_m: F64, dirs: F32, center_m: F64, radii_m: F64) -> tuple[F32, F32]:
    """Hits of an axis-aligned ellipsoid.

    Args:
        origin_m: (3,) ray origin.
        dirs: (N, 3) ray directions.
        center_m: (3,) centre.
        radii_m: (3,) semi-axes along world x, y, z.

    Returns:
        ``t`` (N,) and unit normals (N, 3).
    """
    inv = (1.0 / radii_m).astype(np.float32)
    o = ((origin_m - center_m) * inv).astype(np.float32)
    d = dirs * inv
    a = np.einsum("ij,ij->i", d, d)
    b = rowdot(d, o)
    c = float(o @ o) - 1.0
    disc = b * b - a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / a
    t = np.where((disc >= 0) & (t > 0), t, INF)
    idx = np.flatnonzero(np.isfinite(t))
    n = np.zeros((len(d), 3), np.float32)
    nh = (o + d[idx] * t[idx, None]) * inv
    n[idx] = nh / np.maximum(np.linalg.norm(nh, axis=1, keepdims=True), 1e-9)
    return t, n


def to_local(origin_m: F64, dirs: F32, base_m: F64, rotation: F64) -> tuple[F64, F32]:
    """Express rays in a local frame with origin ``base_m`` and local-to-world ``rotation`` (3, 3)."""
    o = (origin_m - base_m) @ rotation
    d = dirs if np.array_equal(rotation, np.eye(3)) else rowmat(dirs, rotation)
    return o, d


def frustum_roots(o: F64, d: F32, radius0_m: float, flare: float) -> tuple[F32, F32, B]:
    """Both intersections with the infinite cone ``x² + y² = (r0 + flare·z)²`` in local coordinates.

    Args:
        o: (3,) local ray origin.
        d: (N, 3) local directions.
        radius0_m: radius at ``z = 0``.
        flare: radius growth per metre of height (0 for a cylinder).

    Returns:
        Smaller root, larger root (N,) and whether the ray meets the surface at all (N,).
    """
    k = float(flare)
    ox, oy, oz = (float(v) for v in o)
    rz = radius0_m + k * oz
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    a = dx * dx + dy * dy - (k * k) * (dz * dz)
    b = 2.0 * (ox * dx + oy * dy - (k * rz) * dz)
    c = ox * ox + oy * oy - rz * rz
    disc = b * b - (4.0 * c) * a
    ok = (disc >= 0) & (np.abs(a) > 1e-12)
    sq = np.sqrt(np.maximum(disc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 0.5 / a
        r1 = (-b - sq) * inv
        r2 = (-b + sq) * inv
    lo = np.where(ok, np.minimum(r1, r2), INF)
    hi = np.where(ok, np.maximum(r1, r2), INF)
    return lo, hi, ok


def frustum_normal(p: F32, flare: float, radius0_m: float) -> F32:
    """Outward unit normals (N, 3) of the cone wall at local points ``p`` (N, 3)."""
    r = np.maximum(np.hypot(p[:, 0], p[:, 1]), 1e-9)
    scale = 1.0 / np.sqrt(1.0 + flare * flare)
    n = np.empty((len(p), 3), np.float32)
    n[:, 0] = p[:, 0] / r * scale
    n[:, 1] = p[:, 1] / r * scale
    n[:, 2] = -flare * scale
    return n


def local_z(o: F64, d: F32, t: F32) -> F32:
    """Local z of the points ``o + t d`` (N,), NaN-free where ``t`` is infinite."""
    tt = np.where(np.isfinite(t), t, 0)
    return float(o[2]) + d[:, 2] * tt


def disk(o: F64, d: F32, height_m: float, radius_m: float) -> F32:
    """Hits of the disk ``z = height_m, x² + y² ≤ radius_m²`` in local coordinates (N,)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (float(height_m) - float(o[2])) / d[:, 2]
    ok = np.isfinite(t) & (t > 0)
    tt = np.where(ok, t, 0)
    x = float(o[0]) + d[:, 0] * tt
    y = float(o[1]) + d[:, 1] * tt
    ok &= x * x + y * y <= radius_m * radius_m
    return np.where(ok, t, INF)


def closed_frustum(
    origin_m: F64, dirs: F32, base_m: F64, rotation: F64, radii_m: tuple[float, float], height_m: float
) -> tuple[F32, F32, F32]:
    """Hits of a closed cone frustum (a capped cylinder when both radii agree).

    Args:
        origin_m: (3,) ray origin.
        dirs: (N, 3) ray directions.
        base_m: (3,) centre of the bottom cap.
        rotation: (3, 3) local-to-world rotation; the local z axis is the frustum's axis.
        radii_m: (bottom, top) radius.
        height_m: axial length.

    Returns:
        ``t`` (N,), world unit normals (N, 3) and local height of the hit (N,), metres.
    """
    o, d = to_local(origin_m, dirs, base_m, rotation)
    flare = (radii_m[1] - radii_m[0]) / height_m
    lo, _, _ = frustum_roots(o, d, radii_m[0], flare)
    z_lo = local_z(o, d, lo)
    side = np.where((lo > 0) & (z_lo >= 0) & (z_lo <= height_m), lo, INF)
    bottom = disk(o, d, 0.0, radii_m[0])
    top = disk(o, d, height_m, radii_m[1])
    t = np.minimum(side, np.minimum(bottom, top))
    idx = np.flatnonzero(np.isfinite(t))
    p = o.astype(np.float32) + d[idx] * t[idx, None]
    n_hit = frustum_normal(p, flare, radii_m[0])
    n_hit[t[idx] == top[idx]] = (0.0, 0.0, 1.0)
    n_hit[t[idx] == bottom[idx]] = (0.0, 0.0, -1.0)
    n = np.zeros((len(d), 3), np.float32)
    n[idx] = rowmat(n_hit, rotation.T)
    z = np.zeros(len(d), np.float32)
    z[idx] = p[:, 2]
    return t, n, z


def tube(origin_m: F64, dirs: F32, points_m: F64, radii_m: F64) -> tuple[F32, F32]:
    """Hits of a tube swept by a sphere of varying radius along a polyline.

    Args:
        origin_m: (3,) ray origin.
        dirs: (N, 3) ray directions.
        points_m: (K + 1, 3) polyline vertices.
        radii_m: (K + 1,) tube radius at each vertex.

    Returns:
        ``t`` (N,) and the signed lateral offset (N,) of the ray from the tube axis in units of the
        local radius (−1…1; 0 on the axis), used for refraction.
    """
    norm = np.linalg.norm(dirs, axis=1, keepdims=True)
    dn = (dirs / norm).astype(np.float64)
    p0, seg = points_m[:-1], np.diff(points_m, axis=0)
    w0 = origin_m[None, :] - p0
    b = rowmat(dn, seg.T)
    c = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-12)
    d_ = rowmat(dn, w0.T)
    e = np.einsum("ij,ij->i", seg, w0)
    denom = np.maximum(c[None, :] - b * b, 1e-12)
    u = np.clip((e[None, :] - b * d_) / denom, 0.0, 1.0)
    q = p0[None] + u[..., None] * seg[None]
    t_ray = np.einsum("nj,nkj->nk", dn, q - origin_m)
    closest = origin_m + t_ray[..., None] * dn[:, None, :]
    dist2 = np.einsum("nkj,nkj->nk", closest - q, closest - q)
    r = radii_m[:-1][None] + u * np.diff(radii_m)[None]
    hit = dist2 < r * r
    t_hit = np.where(hit, t_ray - np.sqrt(np.maximum(r * r - dist2, 0)), np.inf)
    k = np.argmin(t_hit, axis=1)
    rows = np.arange(len(dirs))
    t_min = t_hit[rows, k]
    side = np.sign(np.cross(seg[k], closest[rows, k] - q[rows, k])[:, 1] + 1e-12)
    offset = side * np.sqrt(dist2[rows, k]) / np.maximum(r[rows, k], 1e-9)
    depth = t_min / norm[:, 0]
    return np.where(t_min > 0, depth, np.inf).astype(np.float32), np.clip(offset, -1, 1).astype(np.float32)
