"""Z-buffer rendering of a :class:`~uwlpd.synth.scene.Scene` from one camera.

The static layer (wall, floor, towel-covered table, robot wrist) is ray-cast once per camera; each
frame copies it and ray-casts only the moving objects inside their pixel boxes. A :class:`View`
holds the nearest solid surface per pixel and, separately, the nearest liquid, so the visible
liquid is exactly where the liquid is nearer than everything else.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uwlpd.synth import raycast as rc
from uwlpd.synth.camera import Camera
from uwlpd.synth.scene import LID_BAND_M, SPILL_CENTER_M, SPILL_RADII_M, Obj, Scene, State

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
U8 = NDArray[np.uint8]

LIGHT = np.array([-0.35, -0.6, 1.0], dtype=np.float32) / np.float32(np.linalg.norm([-0.35, -0.6, 1.0]))
TABLE_BACK_Y_M = 0.6
FLOOR_Z_M = -0.75
WALL_Y_M = 2.4
Roi = tuple[slice, slice]


@dataclass(frozen=True)
class StaticLayer:
    """What never moves, seen from one camera.

    Attributes:
        t: (H, W) float32 z-depth of the nearest static surface, metres.
        obj: (H, W) uint8 :class:`Obj` id.
        rgb: (H, W, 3) uint8 color of the static surfaces.
        temp_c: (H, W) float32 temperature of the static surfaces, °C.
    """

    t: F32
    obj: U8
    rgb: U8
    temp_c: F32


@dataclass
class View:
    """One render.

    Attributes:
        t: (H, W) float32 z-depth of the nearest solid (non-liquid) surface, metres.
        obj: (H, W) uint8 id of that surface.
        shade: (H, W) float32 Lambertian shade of moving surfaces (0–1).
        liquid_t: (H, W) float32 z-depth of the nearest liquid, ``inf`` where none, metres.
        liquid_obj: (H, W) uint8 ``Obj.POOL`` / ``Obj.STREAM`` where there is liquid, else 0.
        offset: (H, W) float32 lateral position across the stream (−1…1), for refraction.
    """

    t: F32
    obj: U8
    shade: F32
    liquid_t: F32
    liquid_obj: U8
    offset: F32

    @property
    def visible_liquid(self) -> NDArray[np.bool_]:
        """(H, W) bool: liquid is the nearest surface."""
        return np.asarray(self.liquid_t < self.t)


def axis_rotation(axis: F64) -> F64:
    """(3, 3) local-to-world rotation whose local z axis is ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _shade(normals: F32) -> F32:
    return (0.35 + 0.65 * np.clip(rc.rowdot(normals, LIGHT), 0.0, 1.0)).astype(np.float32)


def _robot_parts(scene: Scene) -> list[tuple[F64, F64, float, float]]:
    """(base, axis, radius, length) of the wrist and forearm that hold the source."""
    wrist0 = scene.pivot_m + np.array([0.0, scene.source.radius_top_m + 0.005, 0.0])
    wrist1 = wrist0 + np.array([0.0, 0.11, 0.0])
    elbow = wrist1 + np.array([-scene.pour_sign * 0.05, 0.35, 0.40])
    return [
        (wrist0, wrist1 - wrist0, 0.038, 0.11),
        (wrist1, elbow - wrist1, 0.048, float(np.linalg.norm(elbow - wrist1))),
    ]


def build_static(camera: Camera, scene: Scene, robot: bool = True) -> StaticLayer:
    """Ray-cast the static layer of ``scene`` from ``camera``; ``robot=False`` leaves the arm out."""
    w, h = camera.size
    o = camera.position_m
    d = camera.dirs.reshape(-1, 3)
    t_table = rc.plane_z(o, d, 0.0)
    p = o + d * np.where(np.isfinite(t_table), t_table, 0)[:, None]
    t_table = np.where(p[:, 1] < TABLE_BACK_Y_M, t_table, rc.INF)
    layers = [
        (rc.plane_y(o, d, WALL_Y_M), Obj.WALL),
        (rc.plane_z(o, d, FLOOR_Z_M), Obj.FLOOR),
        (t_table, Obj.TABLE),
    ]
    for base, axis, radius, length in _robot_parts(scene) if robot else []:
        t_part, _, _ = rc.closed_frustum(o, d, base, axis_rotation(axis), (radius, radius), length)
        layers.append((t_part, Obj.ROBOT))
    t = np.full(len(d), np.inf, dtype=np.float32)
    obj = np.zeros(len(d), dtype=np.uint8)
    for t_layer, oid in layers:
        m = t_layer < t
        t[m] = t_layer[m]
        obj[m] = oid
    pts = o + d * np.where(np.isfinite(t), t, 0)[:, None]
    if scene.phenomena.spill:
        ex = ((pts[:, 0] - SPILL_CENTER_M[0]) / SPILL_RADII_M[0]) ** 2
        ey = ((pts[:, 1] - SPILL_CENTER_M[1]) / SPILL_RADII_M[1]) ** 2
        obj[(obj == Obj.TABLE) & (ex + ey <= 1.0)] = Obj.SPILL
    rgb, temp = _static_appearance(pts, obj)
    return StaticLayer(t.reshape(h, w), obj.reshape(h, w), rgb.reshape(h, w, 3), temp.reshape(h, w))


def _static_appearance(pts: F64, obj: U8) -> tuple[U8, F32]:
    """Procedural color (N, 3) uint8 and temperature (N,) °C of static hit points (N, 3)."""
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    weave = 7.0 * np.sin(2 * np.pi * x / 0.006) * np.sin(2 * np.pi * y / 0.006)
    folds = 12.0 * np.sin(2 * np.pi * (1.3 * x + 0.7 * y) / 0.35)
    stripe = (np.mod(y + 0.05, 0.2) < 0.025)[:, None]
    towel = np.where(stripe, [[95.0, 115.0, 165.0]], [[214.0, 208.0, 196.0]]) + (weave + folds)[:, None]
    wall = np.tile([[182.0, 180.0, 172.0]], (len(pts), 1))
    door = (x > -1.1) & (x < -0.5) & (z < 1.2)
    poster = (x > 0.35) & (x < 0.9) & (z > 0.25) & (z < 0.85)
    wall[door] = [125.0, 95.0, 65.0]
    wall[poster] = [70.0, 95.0, 150.0]
    rgb = np.zeros((len(pts), 3))
    temp = np.full(len(pts), 22.0)
    table = (obj == Obj.TABLE) | (obj == Obj.SPILL)
    rgb[table] = towel[table]
    rgb[obj == Obj.SPILL] *= 0.72
    rgb[obj == Obj.WALL] = wall[obj == Obj.WALL]
    rgb[obj == Obj.FLOOR] = [120.0, 114.0, 108.0]
    rgb[obj == Obj.ROBOT] = [55.0, 55.0, 60.0]
    temp[table] = 21.8 + 0.2 * np.sin(2 * np.pi * (1.3 * x + 0.7 * y) / 0.35)[table]
    temp[obj == Obj.SPILL] = 45.0
    temp[obj == Obj.WALL] = 22.5 + 0.8 * door[obj == Obj.WALL]
    temp[obj == Obj.FLOOR] = 21.0
    temp[obj == Obj.ROBOT] = 27.5
    return np.clip(rgb, 0, 255).astype(np.uint8), temp.astype(np.float32)


def _put(view: View, roi: Roi, t_new: F32, obj_new: U8 | int, shade: F32) -> None:
    tv = view.t[roi]
    m = t_new < tv
    tv[m] = t_new[m]
    view.obj[roi][m] = obj_new[m] if isinstance(obj_new, np.ndarray) else obj_new
    view.shade[roi][m] = shade[m]


def _rays(camera: Camera, roi: Roi) -> tuple[F32, tuple[int, int]]:
    rows, cols = roi
    shape = (rows.stop - rows.start, cols.stop - cols.start)
    return camera.rays(rows, cols), shape


def _box(center: F64, half: F64) -> F64:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    return np.asarray(center + signs * half)


def _ring(base: F64, radius_m: float, z_m: float, rotation: F64, n: int = 24) -> F64:
    """(n, 3) world points on a circle of ``radius_m`` at local height ``z_m`` of a frame at ``base``."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    local = np.stack([radius_m * np.cos(a), radius_m * np.sin(a), np.full(n, z_m)], axis=1)
    return np.asarray(base + local @ rotation.T)


def _draw_target(view: View, camera: Camera, scene: Scene, state: State) -> None:
    tg = scene.target
    c = state.target_center_m
    rims = np.concatenate(
        [_ring(c, tg.radius_bottom_m, 0.0, np.eye(3)), _ring(c, tg.radius_top_m, tg.height_m, np.eye(3))]
    )
    roi = camera.roi(rims, 0.003)
    if roi is None:
        return
    d, shape = _rays(camera, roi)
    o = camera.position_m - c
    lo, hi, _ = rc.frustum_roots(o, d, tg.radius_bottom_m, tg.flare)
    z_lo, z_hi = rc.local_z(o, d, lo), rc.local_z(o, d, hi)
    outer = (lo > 0) & (z_lo >= 0) & (z_lo <= tg.height_m)
    t_top = rc.disk(o, d, tg.height_m, tg.radius_top_m)
    through = np.isfinite(t_top) & ~outer
    t_floor = rc.disk(o, d, tg.floor_m, tg.radius_at(tg.floor_m) + 1e-3)
    on_floor = through & (t_floor < hi)
    inner = through & ~on_floor & (z_hi >= tg.floor_m) & (z_hi <= tg.height_m)
    t = np.where(outer, lo, np.where(on_floor, t_floor, np.where(inner, hi, rc.INF)))
    obj = np.where(outer, np.uint8(Obj.TARGET_OUT), np.uint8(Obj.TARGET_IN)).astype(np.uint8)
    idx = np.flatnonzero(np.isfinite(t))
    p = o.astype(np.float32) + d[idx] * t[idx, None]
    n = rc.frustum_normal(p, tg.flare, tg.radius_bottom_m)
    n[inner[idx]] *= -1.0
    n[on_floor[idx]] = (0.0, 0.0, 1.0)
    shade = np.ones(len(d), np.float32)
    shade[idx] = _shade(n)
    _put(view, roi, t.reshape(shape), obj.reshape(shape), shade.reshape(shape))
    if state.level_m > tg.floor_m:
        _draw_liquid_body(view, camera, scene, state, roi, idx)


def _draw_liquid_body(
    view: View, camera: Camera, scene: Scene, state: State, roi: Roi, idx: NDArray[np.intp]
) -> None:
    """The liquid in the target: a closed frustum from the floor to the level, 1 mm inside the wall.

    Its top is the visible surface seen through the opening; its sides lie just behind the walls,
    so they count as liquid on the ray (all liquid) but never as visible liquid. Only the rays
    that hit the container (flat indices ``idx`` into the box ``roi``) can meet it.
    """
    rays, shape = _rays(camera, roi)
    d = rays[idx]
    tg = scene.target
    inset = 0.001
    base = state.target_center_m + np.array([0.0, 0.0, tg.floor_m])
    radii = (tg.radius_at(tg.floor_m) - inset, tg.radius_at(state.level_m) - inset)
    t_hit, _, _ = rc.closed_frustum(camera.position_m, d, base, np.eye(3), radii, state.level_m - tg.floor_m)
    t = np.full(shape[0] * shape[1], np.inf, np.float32)
    t[idx] = t_hit
    _put_liquid(view, roi, t.reshape(shape), Obj.POOL, np.zeros(shape, np.float32))


def _put_liquid(view: View, roi: Roi, t_new: F32, oid: Obj, offset: F32) -> None:
    tv = view.liquid_t[roi]
    m = t_new < tv
    tv[m] = t_new[m]
    view.liquid_obj[roi][m] = oid
    view.offset[roi][m] = offset[m]


def _draw_source(view: View, camera: Camera, scene: Scene, state: State) -> None:
    s = scene.source
    base, rot = state.source_base_m, state.source_rotation
    rims = np.concatenate(
        [_ring(base, s.radius_bottom_m, 0.0, rot), _ring(base, s.radius_top_m, s.height_m, rot)]
    )
    roi = camera.roi(rims, 0.003)
    if roi is None:
        return
    d, shape = _rays(camera, roi)
    t, n, z = rc.closed_frustum(
        camera.position_m,
        d,
        state.source_base_m,
        state.source_rotation,
        (s.radius_bottom_m, s.radius_top_m),
        s.height_m,
    )
    obj = np.where(z > s.height_m - LID_BAND_M, np.uint8(Obj.LID), np.uint8(Obj.SOURCE)).astype(np.uint8)
    _put(view, roi, t.reshape(shape), obj.reshape(shape), _shade(n).reshape(shape))


def draw_ellipsoid(view: View, camera: Camera, center: F64, radii: F64, oid: Obj) -> None:
    """Z-buffer an axis-aligned ellipsoid (``center`` (3,), ``radii`` (3,), metres) into ``view``."""
    roi = camera.roi(_box(center, radii), 0.0)
    if roi is None:
        return
    d, shape = _rays(camera, roi)
    t, n = rc.ellipsoid(camera.position_m, d, center, radii)
    _put(view, roi, t.reshape(shape), int(oid), _shade(n).reshape(shape))


def _draw_cylinder(
    view: View, camera: Camera, base: F64, tip: F64, radius_m: float, oid: Obj, pieces: int = 4
) -> None:
    """Z-buffer a capped cylinder from ``base`` to ``tip`` (3,), metres.

    Cast as ``pieces`` shorter cylinders, each inside its own pixel box, so a long diagonal arm
    does not cost its whole bounding rectangle. The inner caps lie inside the union and are never
    the nearest surface, so the result is the same.
    """
    axis = tip - base
    rot = axis_rotation(axis)
    length = float(np.linalg.norm(axis)) / pieces
    for k in range(pieces):
        start = base + axis * (k / pieces)
        roi = camera.roi(np.stack([start, start + axis / pieces]), radius_m)
        if roi is None:
            continue
        d, shape = _rays(camera, roi)
        t, n, _ = rc.closed_frustum(camera.position_m, d, start, rot, (radius_m, radius_m), length)
        _put(view, roi, t.reshape(shape), int(oid), _shade(n).reshape(shape))


def draw_stream(view: View, camera: Camera, state: State) -> None:
    """Ray-cast the stream segment by segment, each only inside its own pixel box."""
    if state.stream_m is None or state.stream_radius_m is None:
        return
    pts, radii = state.stream_m, state.stream_radius_m
    for i in range(len(pts) - 1):
        r_max = float(max(radii[i], radii[i + 1]))
        if r_max <= 0:
            continue
        roi = camera.roi(pts[i : i + 2], r_max)
        if roi is None:
            continue
        d, shape = _rays(camera, roi)
        t, offset = rc.tube(camera.position_m, d, pts[i : i + 2], radii[i : i + 2])
        _put_liquid(view, roi, t.reshape(shape), Obj.STREAM, offset.reshape(shape))


def empty_view(h: int, w: int) -> View:
    """A (h, w) view with nothing in it (every depth ``inf``)."""
    return View(
        t=np.full((h, w), np.inf, np.float32),
        obj=np.zeros((h, w), np.uint8),
        shade=np.ones((h, w), np.float32),
        liquid_t=np.full((h, w), np.inf, np.float32),
        liquid_obj=np.zeros((h, w), np.uint8),
        offset=np.zeros((h, w), np.float32),
    )


def silhouettes(camera: Camera, scene: Scene, state: State) -> tuple[F32, F32, F32]:
    """Depth (H, W) float32 of the source, the target and all liquid, each rendered alone (inf: absent)."""
    w, h = camera.size
    src, tgt = empty_view(h, w), empty_view(h, w)
    _draw_source(src, camera, scene, state)
    _draw_target(tgt, camera, scene, state)
    draw_stream(tgt, camera, state)
    return src.t, tgt.t, tgt.liquid_t


def render_view(camera: Camera, static: StaticLayer, scene: Scene, state: State) -> View:
    """Render ``state`` of ``scene`` from ``camera`` on top of its ``static`` layer."""
    h, w = static.t.shape
    view = empty_view(h, w)
    view.t[:] = static.t
    view.obj[:] = static.obj
    _draw_target(view, camera, scene, state)
    _draw_source(view, camera, scene, state)
    if state.person_m is not None:
        draw_ellipsoid(view, camera, state.person_m, np.array([0.19, 0.12, 0.32]), Obj.PERSON)
        draw_ellipsoid(view, camera, state.person_m + np.array([0.0, 0.0, 0.45]), np.full(3, 0.1), Obj.SKIN)
    if state.hand_m is not None:
        draw_ellipsoid(view, camera, state.hand_m, np.array([0.03, 0.05, 0.025]), Obj.SKIN)
        tip = state.hand_m + np.array([scene.pour_sign * 0.3, -0.25, 0.22])
        _draw_cylinder(
            view, camera, state.hand_m + np.array([scene.pour_sign * 0.02, 0.0, 0.0]), tip, 0.04, Obj.SLEEVE
        )
    draw_stream(view, camera, state)
    return view
