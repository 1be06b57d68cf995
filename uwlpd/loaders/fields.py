"""Named fields of a trial's frames in physical units: what a :class:`FieldDataset` sample holds.

:data:`FIELDS` lists every field with its shape and dtype for one frame; a window of ``n``
frames (:func:`read_fields`, :class:`FieldSequenceDataset`) adds a leading ``n`` axis to every
per-frame field. ``H, W`` is the color image's size, ``h, w`` the thermal camera's.

Units come from the stored arrays: depth is stored in millimetres (0 = no reading) and served in
metres with NaN where there is no reading; thermal is stored as counts whose CF attributes
(``scale_factor``, ``add_offset``; :mod:`uwlpd.meta.radiometry`) give the temperature, served in
kelvin. ``thermal`` is registered to the color image through the trial's stored calibration, each
pixel at its own depth where the calibration has its parallax
(:func:`uwlpd.calib.register.register_frame`); outside the thermal view the nearest edge value is
repeated, and ``valid`` says which pixels the thermal camera sees.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np

from uwlpd.calib.register import register_frame
from uwlpd.errors import LoaderError
from uwlpd.loaders import inputs as I
from uwlpd.loaders.flowcache import cached_flow, flow_from_gray, partner_range
from uwlpd.meta.geometry import ThermalMap

FlowCachePolicy = Literal["auto", "require", "ignore"]

FIELDS: dict[str, str] = {
    "color": "(H, W, 3) uint8 RGB",
    "depth": "(H, W) float32 metres, NaN where the depth camera has no reading",
    "thermal": "(H, W) float32 kelvin, registered to color through the trial's calibration",
    "thermal_raw": "(h, w) float32 kelvin in the thermal camera's own pixels",
    "thermal_counts": "(h, w) uint16 stored counts (any radiometry, also 'relative')",
    "liquid": "(H, W) uint8, 1 = visible liquid (labels/liquid)",
    "liquid_all": "(H, W) uint8, 1 = liquid incl. occluded (labels/liquid_all; simulated trials)",
    "objects": "(H, W) uint8, 0 none, 1 source, 2 target, 3 liquid (labels/objects; simulated trials)",
    "valid": "(H, W) uint8, 1 = the thermal camera sees the pixel (labels/valid)",
    "flow": "(Hf, Wf, 3) float32 sin(angle), cos(angle), magnitude (px) at flow_size (default H, W)",
    "time": "() int64 nanoseconds since the Unix epoch (time_ns)",
    "time_s": "() float64 seconds since the trial's first frame",
    "K": "(3, 3) float32 color camera matrix, px (one per sample, also in sequences)",
}
"""Field name -> shape, dtype and units of one frame. Every sample also holds ``trial`` (str)
and ``frame`` (int; the first frame of a window)."""

ARRAY_OF: dict[str, str] = {
    "color": "color", "depth": "depth", "thermal": "thermal", "thermal_raw": "thermal",
    "thermal_counts": "thermal", "liquid": "labels/liquid", "liquid_all": "labels/liquid_all",
    "objects": "labels/objects", "valid": "labels/valid", "flow": "color", "time": "time_ns",
    "time_s": "time_ns",
}
"""Field -> the stored array it is read from (``K`` comes from the trial's metadata)."""

PER_SAMPLE = frozenset({"K"})
"""Fields with no frame axis."""


def check_fields(fields: Sequence[str]) -> tuple[str, ...]:
    """``fields`` as a tuple, each known and named once.

    Raises:
        LoaderError: an unknown or repeated name.
    """
    unknown = [f for f in fields if f not in FIELDS]
    if unknown:
        raise LoaderError(f"unknown field(s) {', '.join(map(repr, unknown))}; known: {', '.join(FIELDS)}")
    repeated = sorted({f for f in fields if list(fields).count(f) > 1})
    if repeated:
        raise LoaderError(f"field(s) named twice: {', '.join(repeated)}")
    return tuple(fields)


def trial_problems(trial: Any, fields: Sequence[str], thermal_map: ThermalMap | None) -> list[str]:
    """Why a trial cannot give ``fields`` (empty when it can): missing arrays, calibration, radiometry."""
    problems = [f"field {f!r} needs array {ARRAY_OF[f]!r}" for f in fields
                if f in ARRAY_OF and ARRAY_OF[f] not in trial.arrays]
    if "thermal" in fields and thermal_map is None and "thermal" in trial.arrays:
        problems.append("field 'thermal' (registered) needs the trial's calibration, which the dataset lacks; "
                        "'thermal_raw' gives the thermal camera's own pixels")
    kelvin = [f for f in ("thermal", "thermal_raw") if f in fields and "thermal" in trial.arrays]
    if kelvin and not trial.thermal_radiometry.has_temperature:
        problems.append(f"field(s) {', '.join(kelvin)} need a temperature scale, but the thermal radiometry is "
                        "relative; 'thermal_counts' gives the raw counts")
    if "K" in fields and getattr(trial.meta, "color_camera", None) is None:
        problems.append("field 'K' needs the color camera's intrinsics (color_camera), which the trial lacks")
    return problems


def camera_matrix(trial: Any) -> np.ndarray:
    """(3, 3) float32 camera matrix of the trial's color camera, px."""
    camera = trial.meta.color_camera
    return np.array([[camera.fx, 0.0, camera.cx], [0.0, camera.fy, camera.cy], [0.0, 0.0, 1.0]], np.float32)


class _Window:
    """Reads the fields of frames ``start .. stop - 1`` of one trial, each stored array once."""

    def __init__(self, trial: Any, start: int, stop: int, thermal_map: ThermalMap | None,
                 flow_size: tuple[int, int] | None, flow_cache: FlowCachePolicy) -> None:
        self.trial, self.start, self.stop = trial, start, stop
        self.thermal_map, self.flow_size, self.flow_cache = thermal_map, flow_size, flow_cache
        self._read: dict[str, np.ndarray] = {}

    def array(self, name: str) -> np.ndarray:
        if name not in self._read:
            self._read[name] = np.asarray(self.trial[name][self.start:self.stop])
        return self._read[name]

    def color_size(self) -> tuple[int, int]:
        shape = self.trial.color.shape
        return int(shape[2]), int(shape[1])

    def depth(self) -> np.ndarray:
        depth_mm = self.array("depth")
        return np.where(depth_mm > 0, depth_mm.astype(np.float32) / np.float32(1000.0), np.float32(np.nan))

    def thermal_raw(self) -> np.ndarray:
        return np.asarray(self.trial.thermal_radiometry.kelvin(self.array("thermal")), np.float32)

    def thermal(self) -> np.ndarray:
        assert self.thermal_map is not None
        kelvin, size = self.thermal_raw(), self.color_size()
        depth = self.array("depth") if "depth" in self.trial.arrays else None
        return np.stack([register_frame(k, self.thermal_map, size, None if depth is None else depth[i])
                         for i, k in enumerate(kelvin)])

    def time_s(self) -> np.ndarray:
        first = int(np.asarray(self.trial["time_ns"][0:1])[0])
        return (self.array("time_ns") - first).astype(np.float64) / 1e9

    def flow(self) -> np.ndarray:
        size = self.flow_size or self.color_size()
        cache = None if self.flow_cache == "ignore" else cached_flow(self.trial, size)
        if cache is None and self.flow_cache == "require":
            w, h = size
            raise LoaderError(f"trial {self.trial.id!r} has no cache/flow at {w}x{h}; make it with "
                              f"`uwlpd precompute flow DATASET --size {w}x{h}`")
        if cache is not None:
            return np.asarray(cache[self.start:self.stop]).astype(np.float32)
        frames = len(self.trial)
        first, last = partner_range(self.start, self.stop, frames)
        gray = np.stack([I.to_gray(I.resize_image(c, size)) for c in self.trial.color[first:last + 1]])
        return np.stack([flow_from_gray(gray, first, i, frames).transpose(1, 2, 0)
                         for i in range(self.start, self.stop)])


_READERS: dict[str, Callable[[_Window], np.ndarray]] = {
    "color": lambda w: w.array("color"),
    "depth": _Window.depth,
    "thermal": _Window.thermal,
    "thermal_raw": _Window.thermal_raw,
    "thermal_counts": lambda w: w.array("thermal"),
    "liquid": lambda w: w.array("labels/liquid"),
    "liquid_all": lambda w: w.array("labels/liquid_all"),
    "objects": lambda w: w.array("labels/objects"),
    "valid": lambda w: w.array("labels/valid"),
    "flow": _Window.flow,
    "time": lambda w: w.array("time_ns").astype(np.int64),
    "time_s": _Window.time_s,
    "K": lambda w: camera_matrix(w.trial),
}


def read_fields(trial: Any, start: int, stop: int, fields: Sequence[str], *,
                thermal_map: ThermalMap | None = None, flow_size: tuple[int, int] | None = None,
                flow_cache: FlowCachePolicy = "auto") -> dict[str, np.ndarray]:
    """The fields of frames ``start .. stop - 1`` of a trial, each with a leading frame axis (but ``K``).

    Args:
        trial: an open :class:`~uwlpd.store.Trial` (or an object with its ``arrays``, ``meta``,
            ``thermal_radiometry``, item access and length).
        start, stop: frame range, 0 <= start < stop <= len(trial).
        fields: names from :data:`FIELDS`.
        thermal_map: the trial's calibration map (needed by ``thermal``).
        flow_size: (width, height) the ``flow`` field is computed at (the color is resized to it
            first, as the paper does); default the color's own size.
        flow_cache: ``auto`` uses the trial's ``cache/flow`` when it was made at ``flow_size``
            (:mod:`uwlpd.loaders.flowcache`), ``require`` refuses a trial without one, ``ignore``
            always computes.

    Returns:
        Field name -> array, shapes as :data:`FIELDS` with ``stop - start`` in front.

    Raises:
        LoaderError: an unknown field, or one the trial cannot give (the message says why).
    """
    check_fields(fields)
    problems = trial_problems(trial, fields, thermal_map)
    if problems:
        raise LoaderError(f"trial {trial.id!r}: " + "; ".join(problems))
    window = _Window(trial, start, stop, thermal_map, flow_size, flow_cache)
    return {name: _READERS[name](window) for name in fields}
