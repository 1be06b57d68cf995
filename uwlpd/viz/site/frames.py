"""A trial's player pictures at reduced size: one JPEG strip per shard, one row per frame.

Each row holds the trial's views side by side, each ``tile_width_px`` wide: robot trials show
color with the liquid mask, depth and thermal registered to color; simulated trials show color
with the visible liquid, all liquid (occluded too) and the objects on top. Colours come from
:mod:`uwlpd.viz.images` (mask tint, false colour) as in ``uwlpd show``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from uwlpd.errors import ImageWriteError
from uwlpd.meta.geometry import ThermalMap
from uwlpd.store.dataset import Trial
from uwlpd.viz.images import colorize, overlay_mask
from uwlpd.viz.site.params import WEBP_MAX_PX, SiteParams

OBJECT_RGB = np.array([[0, 0, 0], [230, 120, 40], [70, 160, 90], [0, 200, 255]], np.uint8)
"""Colours of ``labels/objects`` values 0 none, 1 source, 2 target, 3 liquid."""


@dataclass(frozen=True)
class View:
    """One column of the player: its name and what its colours mean."""

    name: str
    legend: str


@dataclass
class Ranges:
    """A trial's colour ranges: depth in mm, thermal in deg C (or counts when ``relative``)."""

    depth_mm: tuple[float, float] | None = None
    thermal: tuple[float, float] | None = None
    relative: bool = False


def tile_size(trial: Trial, params: SiteParams) -> tuple[int, int]:
    """``(width, height)`` of one view, px: the color aspect at ``tile_width_px``."""
    height, width = trial.color.shape[1:3]
    return params.tile_width_px, max(1, round(height * params.tile_width_px / width))


def reduce_image(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` resized to ``size`` (width, height) by area averaging (as the player shows it)."""
    return np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA))


def reduce_mask(mask: np.ndarray, size: tuple[int, int], cover: float) -> np.ndarray:
    """(h, w) bool: reduced pixels where at least ``cover`` of the covered pixels are set."""
    return reduce_image(mask.astype(np.float32), size) >= cover


def color_tile(color: np.ndarray, liquid: np.ndarray, size: tuple[int, int], params: SiteParams) -> np.ndarray:
    """(h, w, 3) uint8: one color frame reduced to ``size`` with its liquid mask tinted over it."""
    return overlay_mask(reduce_image(color, size), reduce_mask(liquid, size, params.mask_cover))


class TrialViews:
    """Draws the player rows of one trial.

    Args:
        trial: the trial. thermal_map: its calibration's map (``None``: no thermal view).
        params: sizes and quality.
    """

    def __init__(self, trial: Trial, thermal_map: ThermalMap | None, params: SiteParams) -> None:
        self.trial = trial
        self.params = params
        self.size = tile_size(trial, params)
        self.thermal_map = thermal_map if "thermal" in trial.arrays else None
        self.ranges = self._ranges()
        self._drawers = self._pick_drawers()

    @property
    def views(self) -> list[View]:
        """The player's columns, left to right."""
        return [view for view, _draw in self._drawers]

    def row(self, index: int) -> np.ndarray:
        """(h, n * w, 3) uint8 RGB: every view of frame ``index`` side by side."""
        color = self.trial.color[index]
        return np.concatenate([draw(index, color) for _view, draw in self._drawers], axis=1)

    def _pick_drawers(self) -> list[tuple[View, Callable[[int, np.ndarray], np.ndarray]]]:
        labels = self.trial.labels
        out: list[tuple[View, Callable[[int, np.ndarray], np.ndarray]]] = [
            (View("color + liquid", "liquid mask tinted blue"), self._color)]
        if "depth" in self.trial.arrays and self.ranges.depth_mm is not None:
            lo, hi = self.ranges.depth_mm
            out.append((View("depth", f"{lo / 1000:.2f}-{hi / 1000:.2f} m, near dark, black: no reading"),
                        self._depth))
        if self.thermal_map is not None and self.ranges.thermal is not None:
            lo, hi = self.ranges.thermal
            unit = "counts" if self.ranges.relative else "°C"
            out.append((View("thermal on color", f"{lo:.0f}-{hi:.0f} {unit}, black: not seen"), self._thermal))
        if "liquid_all" in labels:
            out.append((View("all liquid", "occluded liquid too"), self._liquid_all))
        if "objects" in labels:
            out.append((View("objects on top", "orange source, green target, blue liquid"), self._objects))
        return out

    def _ranges(self) -> Ranges:
        n = len(self.trial)
        picks = sorted({round(i * (n - 1) / max(self.params.range_samples - 1, 1)) for i in
                        range(self.params.range_samples)})
        ranges = Ranges()
        if "depth" in self.trial.arrays:
            depth = np.stack([self.trial.depth[i] for i in picks])
            seen = depth[depth > 0]
            if seen.size:
                lo, hi = np.percentile(seen, [2, 98])
                ranges.depth_mm = (float(lo), float(max(hi, lo + 1)))
        if self.thermal_map is not None:
            values = []
            for i in picks:
                temps, valid, ranges.relative = reduced_thermal(self.trial, i, self.thermal_map, self.size)
                values.append(temps[valid])
            flat = np.concatenate(values)
            if flat.size:
                lo, hi = np.percentile(flat, [1, 99.9])
                ranges.thermal = (float(lo), float(max(hi, lo + 1e-3)))
        return ranges

    def _color(self, index: int, color: np.ndarray) -> np.ndarray:
        return color_tile(color, self.trial.labels.liquid[index], self.size, self.params)

    def _depth(self, index: int, _color: np.ndarray) -> np.ndarray:
        assert self.ranges.depth_mm is not None
        depth = self.trial.depth[index]
        small = reduce_image(depth.astype(np.float32), self.size)
        seen = reduce_image((depth > 0).astype(np.float32), self.size) > 0.5
        lo, hi = self.ranges.depth_mm
        return colorize(small, seen, lo, hi, cv2.COLORMAP_VIRIDIS)

    def _thermal(self, index: int, _color: np.ndarray) -> np.ndarray:
        assert self.thermal_map is not None and self.ranges.thermal is not None
        small, seen, _relative = reduced_thermal(self.trial, index, self.thermal_map, self.size)
        lo, hi = self.ranges.thermal
        return colorize(small, seen, lo, hi, cv2.COLORMAP_INFERNO)

    def _liquid_all(self, index: int, color: np.ndarray) -> np.ndarray:
        return color_tile(color, self.trial.labels["liquid_all"][index], self.size, self.params)

    def _objects(self, index: int, _color: np.ndarray) -> np.ndarray:
        objects = np.clip(self.trial.labels["objects"][index], 0, len(OBJECT_RGB) - 1)
        small = cv2.resize(objects, self.size, interpolation=cv2.INTER_NEAREST)
        return np.asarray(OBJECT_RGB[small], np.uint8)


def reduced_thermal(trial: Trial, index: int, thermal_map: ThermalMap,
                    size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, bool]:
    """Frame ``index``'s thermal image registered straight onto the reduced color grid ``size``.

    Each reduced pixel samples the thermal frame (bilinear, after a blur matching the reduction so
    it does not alias) where the calibration maps its centre in the color image, at that point's
    depth when the calibration has a parallax and the trial depth (else at the reference depth),
    as :func:`uwlpd.viz.trial.registered_thermal` does at full size, at a fraction of the cost.

    Returns:
        ``(values, valid, relative)``: (h, w) float32 deg C (counts when ``relative``), (h, w)
        bool pixels the thermal camera sees (most of the ``labels/valid`` pixels they cover).
    """
    height, width = trial.color.shape[1:3]
    w, h = size
    u = ((np.arange(w, dtype=np.float32) + 0.5) * (width / w) - 0.5)[None, :]
    v = ((np.arange(h, dtype=np.float32) + 0.5) * (height / h) - 0.5)[:, None]
    reference = thermal_map.reference_depth_m
    inverse_depth = np.full((h, w), 1.0 / reference if reference else 1.0, np.float32)
    if thermal_map.parallax is not None and reference and "depth" in trial.arrays:
        rows = np.clip(np.rint(v[:, 0]).astype(np.intp), 0, height - 1)
        cols = np.clip(np.rint(u[0]).astype(np.intp), 0, width - 1)
        depth_m = trial.depth[index][np.ix_(rows, cols)].astype(np.float32) / np.float32(1000.0)
        inverse_depth = np.where(depth_m > 0, 1.0 / np.maximum(depth_m, 1e-3), inverse_depth).astype(np.float32)
    map_x, map_y = thermal_map.sample_points(u, v, inverse_depth)
    relative = not trial.thermal_radiometry.has_temperature
    frame = np.asarray(trial.thermal[index], np.float32) if relative else np.asarray(trial.thermal_c(index), np.float32)
    sigma = 0.5 * width / w
    if sigma > 0.5:
        frame = np.asarray(cv2.GaussianBlur(frame, (0, 0), sigma), np.float32)
    values = cv2.remap(frame, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if "valid" in trial.labels:
        valid = reduce_image(trial.labels["valid"][index].astype(np.float32), size) > 0.5
    else:
        valid = np.ones((h, w), bool)
    return np.asarray(values, np.float32), valid, relative


def encode_image(rgb: np.ndarray, params: SiteParams, where: str) -> bytes:
    """WebP or JPEG bytes (``params.image_format``) of an (H, W, 3) uint8 RGB image.

    Raises:
        ImageWriteError: OpenCV could not encode it (``where`` names the file it was for).
    """
    if params.image_format == "webp":
        if max(rgb.shape[:2]) > WEBP_MAX_PX:
            raise ImageWriteError(f"{where}: {rgb.shape[1]}x{rgb.shape[0]} px is larger than WebP allows "
                                  f"({WEBP_MAX_PX} px); use fewer frames per strip or smaller tiles")
        flags = [cv2.IMWRITE_WEBP_QUALITY, params.quality]
    else:
        flags = [cv2.IMWRITE_JPEG_QUALITY, params.quality, cv2.IMWRITE_JPEG_OPTIMIZE, 1]
    try:
        ok, data = cv2.imencode(params.suffix, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), flags)
    except cv2.error as exc:
        raise ImageWriteError(f"{where}: could not encode the image ({exc})") from exc
    if not ok:
        raise ImageWriteError(f"{where}: could not encode the image")
    return bytes(data.tobytes())
