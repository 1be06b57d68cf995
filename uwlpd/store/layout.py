"""Format v1 layout: every path, array, dtype, unit, chunk shape and codec in one place.

Both backends build the same logical tree from these specs (DESIGN.md, "Format v1")::

    /                      attrs: uwlpd_format, dataset (DatasetInfo)
    /calibrations/<id>     attrs: CalibrationMeta; points_color, points_thermal
    /trials/<trial_id>     attrs: TrialMeta + complete; time_ns, color, depth, thermal, labels/*
    /catalog               attrs: rows (one flat row per trial)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwlpd.errors import LayoutError
from uwlpd.meta.color_codec import ColorCodec
from uwlpd.meta.radiometry import CENTIKELVIN, RELATIVE, ThermalRadiometry

FORMAT_ATTR = "uwlpd_format"
INFO_ATTR = "dataset"
COMPLETE_ATTR = "complete"
CATALOG_ROWS_ATTR = "rows"

TRIALS = "trials"
CALIBRATIONS = "calibrations"
CATALOG = "catalog"
CACHE_PREFIX = "cache/"
"""Arrays under ``cache/`` (derived data such as optical flow) are optional and free-form."""

PARTIAL_PREFIX = ".partial-"
TRASH_PREFIX = ".trash-"

COMMIT_ATTR = "uwlpd_commit"
"""Group attribute holding a trial's or calibration's commit record (format 1.3), written last:
each array's shape, dtype and codec and each stored file's size and crc32c."""
COLOR_CODEC_ATTR = "color_codec"
"""Root attribute (format 1.4): the dataset's color codec (``jpeg:95``); absent: ``lossless``. The
color array carries the same attribute, and its Zarr metadata names the codec itself."""
CATALOG_CRC_ATTR = "rows_crc32c"
"""Catalog attribute: crc32c of the canonical JSON of its ``rows`` (format 1.3)."""
STORE_ATTRS = (COMPLETE_ATTR, COMMIT_ATTR)
"""Group attributes that belong to the store, not to the metadata."""

LOCK_SUFFIX = ".uwlpd-lock"
STAGE_INFIX = ".stage-"
ZARR_TEMP_SUFFIX = ".partial"
"""zarr-python writes each file as ``<name>.<hex>.partial`` and renames it into place."""

SHARD_FRAMES = 32
"""Frames per shard (Zarr) of every per-frame array."""

CHUNK_FRAMES = 1
"""Frames per inner chunk: one frame is one small read."""

@dataclass(frozen=True)
class Codec:
    """A compressor, described once and translated by each backend.

    Attributes:
        cname: blosc compressor (``"lz4"``, ``"zstd"``, ...) or ``"none"``.
        clevel: compression level.
        shuffle: ``"noshuffle"``, ``"shuffle"`` (bytes) or ``"bitshuffle"``.
    """

    cname: str
    clevel: int
    shuffle: str


@dataclass(frozen=True)
class ArraySpec:
    """One array of a trial or calibration.

    Attributes:
        name: path below the trial group, e.g. ``"labels/liquid"``.
        dtype: the exact numpy dtype stored.
        dims: symbolic shape; ``T`` frames, ``H``/``W`` color size, ``h``/``w`` thermal size,
            ``N`` points, integers are fixed sizes.
        units: value of the ``units`` attribute (``None``: no unit).
        codec: compressor of the array.
        per_frame: whether axis 0 is the frame axis (chunked frame-major and sharded).
        description: what the array holds.
        attrs: further fixed attributes.
        image_codec: a per-frame image codec that replaces ``codec`` (color stored as JPEG or
            JPEG XL, :mod:`uwlpd.store.color_codecs`); ``None``: ``codec``.
    """

    name: str
    dtype: np.dtype[np.generic]
    dims: tuple[str | int, ...]
    units: str | None
    codec: Codec
    per_frame: bool = True
    description: str = ""
    attrs: Mapping[str, object] = field(default_factory=dict)
    image_codec: ColorCodec | None = None
    names: tuple[str, ...] | None = None
    """Dimension names (``None``: :data:`DIM_NAMES` of ``dims``)."""

    def dimension_names(self) -> tuple[str, ...]:
        """The name of each axis (Zarr ``dimension_names``, HDF5 dimension scales, xarray dims).

        >>> TRIAL_ARRAYS["thermal"].dimension_names()
        ('frame', 'thermal_y', 'thermal_x')
        """
        if self.names is not None:
            return self.names
        return tuple(DIM_NAMES.get(d, str(d)) for d in self.dims)

    def default_attrs(self) -> dict[str, object]:
        """Attributes every array of this spec carries."""
        out: dict[str, object] = {"description": self.description, **self.attrs}
        if self.units is not None:
            out["units"] = self.units
        return out

    def chunk_shape(self, shape: tuple[int, ...]) -> tuple[int, ...]:
        """Inner chunk shape for an array of ``shape``."""
        if not self.per_frame:
            return tuple(max(1, s) for s in shape)
        return (CHUNK_FRAMES, *shape[1:])

    def shard_shape(self, shape: tuple[int, ...]) -> tuple[int, ...] | None:
        """Shard shape for an array of ``shape`` (``None``: not sharded)."""
        if not self.per_frame:
            return None
        return (SHARD_FRAMES, *shape[1:])


FAST = Codec("lz4", 5, "noshuffle")
"""Color: blosc lz4. Where it saves less than a third (JPEG-decoded camera color: 1.2-1.3x),
the Zarr writer stores plain blosc copies, which frame reads copy without decoding; clean
renders compress 5-150x. zstd would make camera color 1.8x smaller at 1/3 of the write
speed and 1/4 of the read speed (docs/benchmarks.md)."""
WORDS = Codec("zstd", 1, "shuffle")
"""Derived words (extra arrays a writer is given): byte shuffle + zstd level 1."""
FAST_WORDS = Codec("lz4", 9, "shuffle")
"""Depth and thermal: byte shuffle + lz4. Depth ~4.1x on PrimeSense frames: zstd level 1 makes
it 6.8x smaller, but a trial only ~5 % smaller in all, at 0.7x the write and 0.5x the decode
speed; bit shuffle compresses real depth less. Thermal 1.9x on real Optris frames (zstd: 2.2x)
decoded ~5x faster than with zstd, which held sequential reads below half the speed of
memory-mapped files (docs/benchmarks.md)."""
MASKS = Codec("blosclz", 9, "noshuffle")
"""Labels (0/1, small integers): blosclz, ~190-220x smaller and decoded in ~20 us a 640x480 frame,
where lz4 took 26-70 us (and stored 2-15 % more); zstd would be 3-8x smaller still but 3-15x
slower on every random frame read (docs/benchmarks.md)."""
SMALL = Codec("zstd", 3, "shuffle")
"""Small arrays that are not per frame (stamps, points)."""

FRAME_INDEX = "cache/frame_index"
"""The trial's frame index (format 1.4), computed by the writer from the arrays it commits. Under
``cache/``, where readers of every 1.x accept any array, so readers before 1.4 open such trials."""
FRAME_INDEX_COLUMNS = ("time_ns", "liquid_px", "valid_px", "onset", "depth_residual_ns", "thermal_residual_ns",
                       "dropped_before", "dropped_after")
"""Columns of :data:`FRAME_INDEX`, in order (their meaning: :mod:`uwlpd.store.frames`)."""
FRAME_INDEX_NULL = -1
"""A value :data:`FRAME_INDEX` does not have (no ``labels/valid``, residuals not recorded)."""

DIM_NAMES: dict[str | int, str] = {"T": "frame", "H": "y", "W": "x", "h": "thermal_y", "w": "thermal_x",
                                   "N": "point", 3: "channel", 2: "xy"}
"""Dimension name of each symbolic axis (format 1.4; before, thermal's axes were also ``y``, ``x``)."""

TIME_UNITS = "nanoseconds since 1970-01-01"
"""CF time units of ``time_ns`` (format 1.4): xarray decodes it to exact ``datetime64[ns]``."""
LEGACY_UNITS: dict[str, tuple[str, ...]] = {"time_ns": ("ns",)}
"""Units attributes arrays carried before, still valid (``time_ns`` before 1.4: ``ns``)."""
TIME_COORDINATE = {"coordinates": "time_ns"}
"""CF: the per-frame arrays of a trial name ``time_ns`` as their time coordinate."""


def _flags(*meanings: str) -> dict[str, object]:
    """CF flag attributes of a label array whose value ``i`` means ``meanings[i]``."""
    return {"flag_values": list(range(len(meanings))), "flag_meanings": " ".join(meanings)}


_U8 = np.dtype(np.uint8)
_U16 = np.dtype(np.uint16)

TRIAL_ARRAYS: dict[str, ArraySpec] = {
    spec.name: spec
    for spec in (
        ArraySpec("time_ns", np.dtype(np.int64), ("T",), TIME_UNITS, SMALL, per_frame=False,
                  description="color-clock stamp of each frame, ns since the Unix epoch",
                  attrs={"standard_name": "time", "calendar": "proleptic_gregorian"}),
        ArraySpec("color", _U8, ("T", "H", "W", 3), None, FAST,
                  description="color image, RGB channel order", attrs=TIME_COORDINATE),
        ArraySpec("depth", _U16, ("T", "H", "W"), "mm", FAST_WORDS,
                  description="depth registered to color, 0 = no reading", attrs=TIME_COORDINATE),
        ArraySpec("thermal", _U16, ("T", "h", "w"), None, FAST_WORDS,
                  description="raw thermal counts in the thermal camera's pixels; "
                              "deg C = counts * scale_factor + add_offset", attrs=TIME_COORDINATE),
        ArraySpec("labels/liquid", _U8, ("T", "H", "W"), None, MASKS,
                  description="1 where liquid is visible (detection target)",
                  attrs=_flags("no_liquid", "liquid")),
        ArraySpec("labels/liquid_all", _U8, ("T", "H", "W"), None, MASKS,
                  description="1 where liquid is, occluded or not (simulated data, tracking target)",
                  attrs=_flags("no_liquid", "liquid")),
        ArraySpec("labels/objects", _U8, ("T", "H", "W"), None, MASKS,
                  description="object on top: 0 none, 1 source, 2 target, 3 liquid (simulated data)",
                  attrs=_flags("none", "source", "target", "liquid")),
        ArraySpec("labels/valid", _U8, ("T", "H", "W"), None, MASKS,
                  description="1 where the thermal camera sees the pixel",
                  attrs=_flags("unseen", "seen")),
        ArraySpec(FRAME_INDEX, np.dtype(np.int64), ("T", len(FRAME_INDEX_COLUMNS)), None, SMALL, per_frame=False,
                  description="the frame index: one row per frame, columns named by the columns attribute, "
                              "-1 where a value was not recorded (docs/format.md)",
                  attrs={"columns": list(FRAME_INDEX_COLUMNS), "null_value": FRAME_INDEX_NULL},
                  names=("frame", "frame_index_column")),
    )
}
"""Every array a trial may hold, by name."""

REQUIRED_ARRAYS: dict[str, tuple[str, ...]] = {
    "robot": ("time_ns", "color", "depth", "thermal", "labels/liquid", "labels/valid"),
    "sim": ("time_ns", "color", "labels/liquid", "labels/liquid_all", "labels/objects"),
}
"""Arrays a trial of each domain must have."""

OPTIONAL_ARRAYS: dict[str, tuple[str, ...]] = {
    "robot": (),
    "sim": ("depth",),
}

CALIBRATION_ARRAYS: dict[str, ArraySpec] = {
    spec.name: spec
    for spec in (
        ArraySpec("points_color", np.dtype(np.float32), ("N", 2), "px", SMALL, per_frame=False,
                  description="board corners in the color image, (x, y)"),
        ArraySpec("points_thermal", np.dtype(np.float32), ("N", 2), "px", SMALL, per_frame=False,
                  description="the same corners in the thermal image, (x, y)"),
    )
}


def trial_path(trial_id: str) -> str:
    """Group path of a trial."""
    return f"{TRIALS}/{trial_id}"


def calibration_path(calibration_id: str) -> str:
    """Group path of a calibration."""
    return f"{CALIBRATIONS}/{calibration_id}"


def meta_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """A group's attributes without those of the store (``complete``, the commit record)."""
    return {k: v for k, v in attrs.items() if k not in STORE_ATTRS}


def sibling(path: str, infix: str, tag: str = "") -> str:
    """A hidden name beside the dataset at ``path``: ``<dir>/.<name><infix><tag>``.

    The dataset's lock (``infix`` :data:`LOCK_SUFFIX`), a staged new dataset or HDF5 session
    (:data:`PARTIAL_PREFIX`) and an HDF5 ingest's Zarr staging (:data:`STAGE_INFIX`) live there.
    """
    directory, base = os.path.split(os.path.abspath(path.rstrip("/")))
    return os.path.join(directory, f".{base}{infix}{tag}")


def lock_path(path: str) -> str:
    """The lock file of the local dataset at ``path`` (beside it; it exists while a writer runs)."""
    return sibling(path, LOCK_SUFFIX)


def is_hidden(name: str) -> bool:
    """Whether a child name is a partial write or trash, never a trial."""
    return name.startswith(".")


def allowed_arrays(domain: str) -> tuple[str, ...]:
    """Names of the arrays a trial of ``domain`` may hold (``cache/*`` aside)."""
    return REQUIRED_ARRAYS[domain] + OPTIONAL_ARRAYS[domain]


# -- thermal radiometry ---------------------------------------------------------------------

RADIOMETRY_ATTR = "radiometry"
RADIOMETRY_KEYS = ("units", "scale_factor", "add_offset", "raw_units", RADIOMETRY_ATTR)
"""Attributes of the thermal array that its radiometry profile sets."""

_RAW_UNITS = {(0.01, 0.0): "cK", (0.1, 0.0): "dK", (1.0, 0.0): "K"}


def thermal_attrs(radiometry: ThermalRadiometry) -> dict[str, Any]:
    """The thermal array's radiometry attributes (CF packed data) under ``radiometry``.

    Linear: ``units = "degC"``, ``scale_factor`` (K per count) and ``add_offset`` (deg C), so
    ``deg C = counts * scale_factor + add_offset``; ``raw_units`` (``cK``, ``dK``, ``K``) where the
    counts are a plain unit. Relative: ``units = "1"`` and no scale. Both: ``radiometry``.

    >>> thermal_attrs(CENTIKELVIN)["add_offset"]
    -273.15
    """
    if not radiometry.has_temperature:
        return {"units": "1", RADIOMETRY_ATTR: "relative",
                "description": "raw thermal counts in the thermal camera's pixels; relative radiometry: the "
                               "counts rise with temperature, their scale is unknown"}
    scale, offset = radiometry.cf_scale_offset()
    out: dict[str, Any] = {"units": "degC", "scale_factor": scale, "add_offset": offset, RADIOMETRY_ATTR: "linear"}
    raw = _RAW_UNITS.get((scale, radiometry.offset_k or 0.0))
    if raw is not None:
        out["raw_units"] = raw
    return out


def thermal_array_attrs(trial_id: str, radiometry: ThermalRadiometry | None,
                        given: Mapping[str, Any]) -> dict[str, Any]:
    """Attributes to write on a trial's thermal array: ``given`` plus its profile's.

    Without a profile (a trial from before profiles were recorded) the centikelvin attributes
    are the defaults that ``given`` may override, as they always were.

    Raises:
        LayoutError: ``given`` sets a radiometry attribute the profile contradicts.
    """
    if radiometry is None:
        return {**thermal_attrs(CENTIKELVIN), **given}
    own = thermal_attrs(radiometry)
    clash = [k for k in RADIOMETRY_KEYS if k in given and given[k] != own.get(k)]
    if clash:
        raise LayoutError(
            f"trial {trial_id!r}: thermal attributes {', '.join(f'{k}={given[k]!r}' for k in clash)} contradict "
            f"its thermal_radiometry ({radiometry.describe()}); set the radiometry in TrialMeta.thermal_radiometry"
        )
    return {**given, **own}


def radiometry_of_attrs(attrs: Mapping[str, Any], where: str) -> ThermalRadiometry:
    """The profile a thermal array's attributes describe.

    ``radiometry = "relative"``: relative. Otherwise linear from ``scale_factor`` and
    ``add_offset``, which default to centikelvin (arrays written without them).

    Raises:
        LayoutError: ``scale_factor`` or ``add_offset`` is not a number (``where`` names the array).
    """
    if attrs.get(RADIOMETRY_ATTR) == "relative":
        return RELATIVE
    default_scale, default_offset = CENTIKELVIN.cf_scale_offset()
    scale, offset = attrs.get("scale_factor", default_scale), attrs.get("add_offset", default_offset)
    for key, value in (("scale_factor", scale), ("add_offset", offset)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise LayoutError(f"{where}: attribute {key} is {value!r}, not a number")
    try:
        return ThermalRadiometry.from_cf(scale, offset)
    except ValueError as exc:
        raise LayoutError(f"{where}: scale_factor {scale!r} and add_offset {offset!r} are not a radiometry "
                          f"({exc})") from None
