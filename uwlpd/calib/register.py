"""Registering thermal frames into color pixels: with the calibration's map (an affine of raw
pixels takes ``cv2.warpAffine``; a homography or a lens model a precomputed ``cv2.remap`` grid),
and with each pixel's depth where the calibration measured the parallax."""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.errors import CalibrationError
from uwlpd.meta.geometry import ThermalMap
from uwlpd.recordings.sync import Reindexed

MapLike = ThermalMap | np.ndarray
"""A calibration's :class:`ThermalMap`, or a plain 2x3 affine."""


def _as_map(thermal_map: MapLike) -> ThermalMap:
    return thermal_map if isinstance(thermal_map, ThermalMap) else ThermalMap(np.asarray(thermal_map, np.float64))


def valid_mask(thermal_map: MapLike, thermal_size: tuple[int, int], color_size: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: color pixels the thermal camera sees under the map.

    A pixel is valid when its whole bilinear footprint lies inside the thermal image, so no
    valid pixel mixes in values from outside the view.

    Args:
        thermal_map: thermal -> color. thermal_size, color_size: (width, height), px.
    """
    ones = np.ones((thermal_size[1], thermal_size[0]), np.float32)
    out = np.empty((color_size[1], color_size[0]), np.float32)
    _warp(ones, _as_map(thermal_map), out, cv2.BORDER_CONSTANT)
    return out >= np.float32(0.999)


def _warp(frame: np.ndarray, thermal_map: ThermalMap, out: np.ndarray, border: int) -> None:
    height, width = out.shape
    if thermal_map.is_affine:
        cv2.warpAffine(frame, thermal_map.affine, (width, height), dst=out, flags=cv2.INTER_LINEAR,
                       borderMode=border, borderValue=0.0)
    else:
        map_x, map_y = thermal_map.sample_grid((width, height))
        cv2.remap(frame, map_x, map_y, cv2.INTER_LINEAR, dst=out, borderMode=border, borderValue=0.0)


def register(frames: np.ndarray | Reindexed, thermal_map: MapLike, color_size: tuple[int, int]) -> np.ndarray:
    """Warp thermal frames into color pixels, bilinear.

    Args:
        frames: (T, h, w) or (h, w) thermal values: uint16 counts or float deg C.
        thermal_map: thermal -> color. color_size: (width, height) of the color image.

    Returns:
        (T, H, W) or (H, W), uint16 for uint16 input (rounded) and float32 otherwise; outside
        the thermal view the nearest edge value is repeated (see :func:`valid_mask` for which
        pixels are seen).
    """
    single = frames.ndim == 2
    stack = frames[None] if single else frames
    dtype = np.uint16 if stack.dtype == np.uint16 else np.float32
    out = np.empty((len(stack), color_size[1], color_size[0]), dtype)
    mapping = _as_map(thermal_map)
    for i, frame in enumerate(stack):
        register_into(frame, mapping, out[i])
    return out[0] if single else out


def register_into(frame: np.ndarray, thermal_map: MapLike, out: np.ndarray) -> None:
    """Warp one thermal frame into ``out`` ((H, W) uint16 or float32, the color image's size)."""
    _warp(np.asarray(frame).astype(out.dtype, copy=False), _as_map(thermal_map), out, cv2.BORDER_REPLICATE)


OCCLUSION_M = 0.02
"""A point this much farther than the nearest point on its thermal ray is behind it, m."""


class BoxRegistration:
    """A thermal frame registered into a box of color pixels, each at its own depth.

    Each color pixel samples the thermal image where its point (at the depth the depth camera
    reads for it) is seen, undoing the parallax of the baseline; pixels without a depth reading
    are sampled with the calibration's affine (the reference depth), as by :func:`register`.

    Args:
        frame: (h, w) thermal values. depth_mm: (H, W) uint16 registered to color, 0 = no reading.
        thermal_map: a calibration with its parallax (``thermal_map.parallax`` not ``None``).
        box: ``(x0, y0, x1, y1)`` color pixels, end exclusive.

    Attributes:
        values: (y1 - y0, x1 - x0) thermal values in the frame's dtype (bilinear, edge values
            repeated outside the view).
    """

    def __init__(self, frame: np.ndarray, depth_mm: np.ndarray, thermal_map: ThermalMap,
                 box: tuple[int, int, int, int]) -> None:
        if thermal_map.parallax is None or thermal_map.reference_depth_m is None:
            raise CalibrationError("BoxRegistration needs a calibration with its parallax (boards at several depths)")
        x0, y0, x1, y1 = box
        u = np.arange(x0, x1, dtype=np.float32)[None, :]
        v = np.arange(y0, y1, dtype=np.float32)[:, None]
        self.reference_depth_m = np.float32(thermal_map.reference_depth_m)
        self.z = depth_mm[y0:y1, x0:x1].astype(np.float32) / np.float32(1000.0)
        self.read = self.z > 0
        with np.errstate(divide="ignore"):
            w = np.where(self.read, np.float32(1.0) / self.z - np.float32(1.0) / self.reference_depth_m, 0)
        w = w.astype(np.float32)
        if thermal_map.is_affine:  # the map in closed form, float32
            inverse = cv2.invertAffineTransform(np.asarray(thermal_map.affine, np.float64))
            step = (-inverse[:, :2] @ thermal_map.parallax).astype(np.float32)  # thermal px per 1/m
            map_x = (np.float32(inverse[0, 0]) * u + np.float32(inverse[0, 1]) * v + np.float32(inverse[0, 2])
                     + step[0] * w)
            map_y = (np.float32(inverse[1, 0]) * u + np.float32(inverse[1, 1]) * v + np.float32(inverse[1, 2])
                     + step[1] * w)
        else:
            map_x, map_y = thermal_map.sample_points(u, v, w + np.float32(1.0) / self.reference_depth_m)
        self.values: np.ndarray = cv2.remap(frame, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        self._ix = np.clip(np.rint(map_x).astype(np.intp), 0, frame.shape[1] - 1)
        self._iy = np.clip(np.rint(map_y).astype(np.intp), 0, frame.shape[0] - 1)

    def hidden(self, points: np.ndarray, tolerance_m: float = OCCLUSION_M) -> np.ndarray:
        """Which ``points`` ((h, w) bool) the thermal camera cannot see: a nearer point with a
        depth reading lies on their thermal ray (the camera looks past an edge from a little
        aside). Points without a reading and the others are False."""
        wanted = points & self.read
        return self._behind(wanted, self.read, self.z, tolerance_m)

    def behind_unread(self, points: np.ndarray, tolerance_m: float = OCCLUSION_M) -> np.ndarray:
        """Which ``points`` ((h, w) bool) lie behind a wide region without a depth reading (the
        falling stream), taken at the reference depth where it is sampled: what the thermal
        camera shows for them is uncertain. Thin regions without a reading (dropouts, the lost
        edges of objects) are no occluders."""
        unread = (~self.read).view(np.uint8)
        wide = cv2.morphologyEx(unread, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
        z = np.where(wide, self.reference_depth_m, self.z)
        return self._behind(points & self.read, wide, z, tolerance_m)

    def _behind(self, wanted: np.ndarray, occluders: np.ndarray, z: np.ndarray, tolerance_m: float) -> np.ndarray:
        out = np.zeros(wanted.shape, bool)
        if not wanted.any():
            return out
        ix, iy, zw = self._ix[wanted], self._iy[wanted], z[wanted]
        tolerance = np.float32(tolerance_m)
        # only occluders nearer than some point asked about, on the thermal pixels of those points
        left, right, top, bottom = ix.min() - 1, ix.max() + 1, iy.min() - 1, iy.max() + 1
        near = occluders & (z < zw.max() - tolerance)
        near &= (self._ix >= left) & (self._ix <= right) & (self._iy >= top) & (self._iy <= bottom)
        if near.any():
            out[wanted] = zw > _nearest(self._ix[near], self._iy[near], z[near], ix, iy) + tolerance
        return out


def _nearest(ox: np.ndarray, oy: np.ndarray, oz: np.ndarray, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """A z-buffer of occluders at thermal pixels ``(ox, oy)`` with depths ``oz``, each thermal
    pixel taking the nearest of its 3x3 neighbourhood, read at ``(ix, iy)``: float32 (N,)."""
    left, top = int(min(ox.min(), ix.min())), int(min(oy.min(), iy.min()))
    right, bottom = int(max(ox.max(), ix.max())), int(max(oy.max(), iy.max()))
    buffer = np.full((bottom - top + 1, right - left + 1), np.inf, np.float32)
    np.minimum.at(buffer, (oy - top, ox - left), oz.astype(np.float32))
    nearest = np.asarray(cv2.erode(buffer, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE))
    return np.asarray(nearest[iy - top, ix - left])


def parallax_reach_px(depth_mm: np.ndarray, thermal_map: ThermalMap) -> int:
    """How far (color px, rounded up) the depth readings of a frame can move a pixel from where
    the affine alone puts it: 0 without parallax or readings."""
    if thermal_map.parallax is None or thermal_map.reference_depth_m is None:
        return 0
    # every 2nd pixel: near objects are larger than that; no reading (0) wraps round to 65535
    near_less_one, _, _, _ = cv2.minMaxLoc(depth_mm[::2, ::2] - np.uint16(1))
    if near_less_one >= 65535:
        return 0
    ref = 1.0 / thermal_map.reference_depth_m
    # a reading moves a pixel by |s| |1/z - 1/z_ref|: at most |s| / z_ref for any far point
    reach = max(1000.0 / (near_less_one + 1) - ref, ref) * float(np.linalg.norm(thermal_map.parallax))
    return int(np.ceil(reach))
