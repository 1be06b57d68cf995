"""Thermal radiometry: how a thermal camera's raw values map to temperature.

A profile is ``linear`` (``kelvin = counts * scale_k_per_count + offset_k``) or ``relative``
(counts that grow with temperature, with no known scale). The default is centikelvin, 0.01 K
per count, which is what the UW Liquid Pouring Dataset's camera and uwlpd's synthetic captures
record. In the dataset the thermal array carries the CF packed-data attributes of its profile
(``units``, ``scale_factor``, ``add_offset`` in deg C; ``uwlpd.store.layout.thermal_attrs``).

>>> parse_radiometry("linear:0.1,0").scale_k_per_count
0.1
>>> round(float(CENTIKELVIN.celsius(np.array([29315], np.uint16))[0]), 3)
20.0
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, ValidationInfo, field_validator, model_validator

from uwlpd.errors import NoTemperatureError, RadiometryError
from uwlpd.meta.base import StrictModel, format_validation_error

KELVIN_AT_0C = 273.15
"""0 deg C in kelvin."""

_CENTIKELVIN_SCALE = 0.01


class ThermalRadiometry(StrictModel):
    """How raw thermal values map to kelvin.

    Attributes:
        kind: ``linear``: ``K = counts * scale_k_per_count + offset_k``; ``relative``: the
            counts rise with temperature but their scale is unknown (no temperature).
        scale_k_per_count: kelvin per count (linear only). Default 0.01 (centikelvin).
        offset_k: kelvin at count 0 (linear only). Default 0.
    """

    kind: Literal["linear", "relative"] = Field(
        "linear", description="linear: K = counts * scale_k_per_count + offset_k; relative: counts rise with "
        "temperature, scale unknown (no temperature; ground truth uses relative criteria)."
    )
    scale_k_per_count: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = Field(
        _CENTIKELVIN_SCALE, description="Kelvin per count (linear; default 0.01, centikelvin). Absent for relative."
    )
    offset_k: Annotated[float, Field(allow_inf_nan=False)] | None = Field(
        0.0, description="Kelvin at count 0 (linear; default 0). Absent for relative."
    )

    @model_validator(mode="before")
    @classmethod
    def _relative_has_no_scale(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("kind") == "relative":
            return {"scale_k_per_count": None, "offset_k": None, **data}
        return data

    @field_validator("scale_k_per_count", "offset_k")
    @classmethod
    def _fits_kind(cls, value: float | None, info: ValidationInfo) -> float | None:
        kind = info.data.get("kind")
        if kind == "relative" and value is not None:
            raise ValueError("a relative profile has no temperature scale: leave this field out")
        if kind == "linear" and value is None:
            raise ValueError("a linear profile needs a number here")
        return value

    @property
    def has_temperature(self) -> bool:
        """Whether counts can be turned into a temperature (``linear``)."""
        return self.kind == "linear"

    def cf_scale_offset(self) -> tuple[float, float]:
        """``(scale_factor, add_offset)`` of the CF convention, deg C per count and deg C.

        Raises:
            NoTemperatureError: a relative profile.
        """
        if self.scale_k_per_count is None or self.offset_k is None:
            raise NoTemperatureError("relative thermal counts have no temperature scale")
        return self.scale_k_per_count, round(self.offset_k - KELVIN_AT_0C, 9)

    @classmethod
    def from_cf(cls, scale_factor: float, add_offset: float) -> ThermalRadiometry:
        """The linear profile of CF ``scale_factor`` (K per count) and ``add_offset`` (deg C)."""
        return cls(scale_k_per_count=float(scale_factor), offset_k=round(float(add_offset) + KELVIN_AT_0C, 9))

    def celsius(self, counts: np.ndarray) -> np.ndarray:
        """Counts (any shape) in deg C, float32.

        Raises:
            NoTemperatureError: a relative profile.
        """
        scale, offset = self.cf_scale_offset()
        return np.asarray(counts, np.float32) * np.float32(scale) + np.float32(offset)

    def kelvin(self, counts: np.ndarray) -> np.ndarray:
        """Counts (any shape) in kelvin, float32: ``counts * scale_k_per_count + offset_k``.

        Raises:
            NoTemperatureError: a relative profile.
        """
        if self.scale_k_per_count is None or self.offset_k is None:
            raise NoTemperatureError("relative thermal counts have no temperature scale")
        return np.asarray(counts, np.float32) * np.float32(self.scale_k_per_count) + np.float32(self.offset_k)

    def as_text(self) -> str:
        """The text form :func:`parse_radiometry` reads back: ``relative`` or ``linear:SCALE,OFFSET``."""
        if self.kind == "relative":
            return "relative"
        return f"linear:{self.scale_k_per_count!r},{self.offset_k!r}"

    def describe(self) -> str:
        """Short text for messages: ``linear 0.01 K/count + 0 K`` or ``relative``."""
        if self.kind == "relative":
            return "relative (no temperature scale)"
        return f"linear {self.scale_k_per_count:g} K/count + {self.offset_k:g} K"


CENTIKELVIN = ThermalRadiometry()
"""0.01 K per count (FLIR Lepton TLinear at 0.01 K resolution, uwlpd's synthetic captures)."""
RELATIVE = ThermalRadiometry(kind="relative")
"""Counts with no known scale (an uncalibrated or unknown camera, 8-bit display images)."""

PRESETS: dict[str, ThermalRadiometry] = {
    "centikelvin": CENTIKELVIN,
    "decikelvin": ThermalRadiometry(scale_k_per_count=0.1),
    "optris-ros": ThermalRadiometry(scale_k_per_count=0.1, offset_k=round(KELVIN_AT_0C - 100.0, 9)),
    "relative": RELATIVE,
}
"""Named profiles. ``decikelvin``: 0.1 K per count (FLIR Lepton TLinear at 0.1 K resolution).
``optris-ros``: the ``thermal_image`` topic of the Optris ROS driver (``optris_drivers``),
``deg C = (counts - 1000) / 10``."""


def parse_radiometry(text: str, where: str = "--thermal-radiometry") -> ThermalRadiometry:
    """A profile from its text form: a preset name or ``linear:SCALE_K_PER_COUNT,OFFSET_K``.

    Args:
        text: ``centikelvin``, ``decikelvin``, ``optris-ros``, ``relative`` or e.g.
            ``linear:0.04,0`` (kelvin per count, kelvin at count 0; the offset may be left out).
        where: what the text came from (an option, a trial.yaml field), for messages.

    Raises:
        RadiometryError: an unknown name or values that are not a valid linear profile.
    """
    name = text.strip().lower()
    if name in PRESETS:
        return PRESETS[name]
    if not name.startswith("linear:"):
        raise RadiometryError(
            f"{where}: unknown thermal radiometry {text!r}; use one of {', '.join(PRESETS)} or "
            "linear:SCALE_K_PER_COUNT,OFFSET_K (e.g. linear:0.04,0)"
        )
    parts = [p.strip() for p in name.removeprefix("linear:").split(",")]
    if not 1 <= len(parts) <= 2:
        raise RadiometryError(f"{where}: {text!r}: expected linear:SCALE_K_PER_COUNT,OFFSET_K")
    values: dict[str, float] = {}
    for field, part in zip(("scale_k_per_count", "offset_k"), parts, strict=False):
        try:
            values[field] = float(part)
        except ValueError:
            raise RadiometryError(f"{where}: {text!r}: {field} {part!r} is not a number") from None
    if any(not math.isfinite(v) for v in values.values()):
        bad = next(f for f, v in values.items() if not math.isfinite(v))
        raise RadiometryError(f"{where}: {text!r}: {bad} must be a finite number")
    return validate_radiometry({"kind": "linear", **values}, where)


def validate_radiometry(data: Any, where: str) -> ThermalRadiometry:
    """Validate a mapping as :class:`ThermalRadiometry`, naming every bad field.

    Raises:
        RadiometryError: the mapping is not a valid profile.
    """
    try:
        return ThermalRadiometry.model_validate(data)
    except ValidationError as exc:
        raise RadiometryError(format_validation_error(exc, f"thermal radiometry ({where})")) from None


__all__ = [
    "CENTIKELVIN", "KELVIN_AT_0C", "PRESETS", "RELATIVE", "ThermalRadiometry", "parse_radiometry",
    "validate_radiometry",
]
