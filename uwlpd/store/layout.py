"""Format v1 layout: every path, array, dtype, unit, chunk shape and codec in one place.

Both backends build the same logical tree from these specs (DESIGN.md, "Format v1")::

    /                      attrs: uwlpd_format, dataset (DatasetInfo)
    /calibrations/<id>     attrs: CalibrationMeta; points_color, points_thermal
    /trials/<trial_id>     attrs: TrialMeta + complete; time_ns, color, depth, thermal, labels/*
    /catalog               attrs: rows (one flat row per trial)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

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

SHARD_FRAMES = 32
"""Frames per shard (Zarr) of every per-frame array."""

CHUNK_FRAMES = 1
"""Frames per inner chunk: one frame is one small read."""

THERMAL_SCALE_FACTOR = 0.01
THERMAL_ADD_OFFSET = -273.15
"""Default radiometry: deg C = counts * 0.01 - 273.15 (counts in centikelvin)."""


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
    """

    name: str
    dtype: np.dtype[np.generic]
    dims: tuple[str | int, ...]
    units: str | None
    codec: Codec
    per_frame: bool = True
    description: str = ""
    attrs: Mapping[str, object] = field(default_factory=dict)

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
"""Thermal and derived words: byte shuffle + zstd level 1 (thermal ~2.6x; lz4 gives 2.0-2.5x)."""
FAST_WORDS = Codec("lz4", 9, "shuffle")
"""Depth: byte shuffle + lz4 (~4.1x on PrimeSense frames). zstd level 1 makes depth 6.8x
smaller, but a trial only ~5 % smaller in all, at 0.7x the write and 0.5x the decode speed;
bit shuffle compresses real depth less (docs/benchmarks.md)."""
MASKS = Codec("lz4", 9, "noshuffle")
"""Labels (0/1, small integers): lz4, ~200x smaller and decoded in ~20 us a frame; zstd
would be 3-8x smaller still but 3-15x slower on every random frame read."""
SMALL = Codec("zstd", 3, "shuffle")
"""Small arrays that are not per frame (stamps, points)."""

_U8 = np.dtype(np.uint8)
_U16 = np.dtype(np.uint16)

TRIAL_ARRAYS: dict[str, ArraySpec] = {
    spec.name: spec
    for spec in (
        ArraySpec("time_ns", np.dtype(np.int64), ("T",), "ns", SMALL, per_frame=False,
                  description="color-clock stamp of each frame, ns since the Unix epoch"),
        ArraySpec("color", _U8, ("T", "H", "W", 3), None, FAST,
                  description="color image, RGB channel order"),
        ArraySpec("depth", _U16, ("T", "H", "W"), "mm", FAST_WORDS,
                  description="depth registered to color, 0 = no reading"),
        ArraySpec("thermal", _U16, ("T", "h", "w"), "degC", WORDS,
                  description="raw thermal counts in the thermal camera's pixels; "
                              "deg C = counts * scale_factor + add_offset",
                  attrs={"scale_factor": THERMAL_SCALE_FACTOR, "add_offset": THERMAL_ADD_OFFSET,
                         "raw_units": "cK"}),
        ArraySpec("labels/liquid", _U8, ("T", "H", "W"), None, MASKS,
                  description="1 where liquid is visible (detection target)"),
        ArraySpec("labels/liquid_all", _U8, ("T", "H", "W"), None, MASKS,
                  description="1 where liquid is, occluded or not (simulated data, tracking target)"),
        ArraySpec("labels/objects", _U8, ("T", "H", "W"), None, MASKS,
                  description="object on top: 0 none, 1 source, 2 target, 3 liquid (simulated data)"),
        ArraySpec("labels/valid", _U8, ("T", "H", "W"), None, MASKS,
                  description="1 where the thermal camera sees the pixel"),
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


def is_hidden(name: str) -> bool:
    """Whether a child name is a partial write or trash, never a trial."""
    return name.startswith(".")


def allowed_arrays(domain: str) -> tuple[str, ...]:
    """Names of the arrays a trial of ``domain`` may hold (``cache/*`` aside)."""
    return REQUIRED_ARRAYS[domain] + OPTIONAL_ARRAYS[domain]
