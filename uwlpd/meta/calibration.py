"""Thermal-to-color calibration metadata (DESIGN.md, "Calibration")."""

from __future__ import annotations

from pydantic import Field, field_validator, model_validator

from uwlpd.meta.base import StrictModel


class BoardSpec(StrictModel):
    """A checkerboard by its inner corners."""

    cols: int = Field(9, ge=2, description="Inner corners along a row.")
    rows: int = Field(6, ge=2, description="Inner corners along a column.")


class CalibrationMeta(StrictModel):
    """A 2x3 affine ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]`` and how well it fits."""

    calibration_id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
    affine: list[list[float]] = Field(
        description="2x3 thermal->color affine, pixels; exact at reference_depth_m when parallax is set."
    )
    parallax_px_m: list[float] | None = Field(
        None, description="Parallax vector s, color px x m: a point at color-frame depth Z maps to "
        "affine @ [x, y, 1] + s * (1/Z - 1/reference_depth_m). None: measured at one depth only."
    )
    reference_depth_m: float | None = Field(None, gt=0, description="Depth where affine is exact, m.")
    rmse_px: float = Field(ge=0, description="Overall RMSE of the fit over the inlier corners, px.")
    frame_rmse_px: dict[str, float] = Field(
        default_factory=dict, description="RMSE per frame used, px, keyed by frame name."
    )
    frames_used: list[str] = Field(default_factory=list)
    frames_rejected: list[str] = Field(default_factory=list, description="Frames dropped as outliers.")
    board: BoardSpec = Field(default_factory=BoardSpec)
    color_size: list[int] = Field(description="Color image [width, height], px.")
    thermal_size: list[int] = Field(description="Thermal image [width, height], px.")
    source: str = Field("", description="Calibration recording it was computed from.")
    uwlpd_version: str = ""
    created: str = ""

    @field_validator("affine")
    @classmethod
    def _two_by_three(cls, value: list[list[float]]) -> list[list[float]]:
        if len(value) != 2 or any(len(row) != 3 for row in value):
            raise ValueError("affine must be 2 rows of 3 numbers")
        return value

    @field_validator("parallax_px_m")
    @classmethod
    def _two(cls, value: list[float] | None) -> list[float] | None:
        if value is not None and len(value) != 2:
            raise ValueError("parallax_px_m must be 2 numbers")
        return value

    @model_validator(mode="after")
    def _parallax_has_depth(self) -> CalibrationMeta:
        if (self.parallax_px_m is None) != (self.reference_depth_m is None):
            raise ValueError("parallax_px_m and reference_depth_m are set together")
        return self

    @field_validator("color_size", "thermal_size")
    @classmethod
    def _size(cls, value: list[int]) -> list[int]:
        if len(value) != 2 or any(v <= 0 for v in value):
            raise ValueError("size must be [width, height] with positive values")
        return value
