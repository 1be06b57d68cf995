"""Thermal-to-color calibration metadata (DESIGN.md, "Calibration")."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from uwlpd.meta.base import StrictModel
from uwlpd.meta.geometry import ThermalMap, lens_or_none
from uwlpd.meta.trial import CameraModel

MAPPINGS = ("affine", "homography")
"""Thermal -> color mapping models: the paper's affine, or a homography (a tilted or wide view)."""


class BoardSpec(StrictModel):
    """A checkerboard by its inner corners."""

    cols: int = Field(9, ge=2, description="Inner corners along a row.")
    rows: int = Field(6, ge=2, description="Inner corners along a column.")


class LensMeta(CameraModel):
    """A camera's intrinsics and distortion as a calibration used them."""

    source: Literal["camera_info", "file", "estimated"] = Field(
        description="Where they came from: the recording's CameraInfo, a camera YAML, or the board views."
    )
    reprojection_rmse_px: float | None = Field(
        None, ge=0, description="RMS reprojection error of the board views when estimated, px."
    )


class ModelResiduals(StrictModel):
    """How well one mapping model fits the views used."""

    rmse_px: float = Field(ge=0, description="Overall RMSE in color px.")
    rmse_thermal_px: float = Field(ge=0, description="Overall RMSE in thermal px.")
    frame_rmse_thermal_px: dict[str, float] = Field(default_factory=dict, description="Per view, thermal px.")
    frame_rmse_px: dict[str, float] = Field(default_factory=dict, description="Per view, color px.")


class CalibrationMeta(StrictModel):
    """A 2x3 affine ``T`` with ``T @ [x_t, y_t, 1] = [x_c, y_c]`` (or a homography), lens models
    and how well it fits."""

    calibration_id: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
    affine: list[list[float]] = Field(
        description="2x3 thermal->color affine, pixels; exact at reference_depth_m when parallax is set."
    )
    parallax_px_m: list[float] | None = Field(
        None, description="Parallax vector s, color px x m: a point at color-frame depth Z maps to "
        "affine @ [x, y, 1] + s * (1/Z - 1/reference_depth_m). None: measured at one depth only."
    )
    reference_depth_m: float | None = Field(None, gt=0, description="Depth where affine is exact, m.")
    mapping: Literal["affine", "homography"] = Field(
        "affine", description="The model ingest registers with; homography: the 3x3 in homography."
    )
    homography: list[list[float]] | None = Field(
        None, description="3x3 thermal->color homography between undistorted pixels (mapping homography)."
    )
    thermal_lens: LensMeta | None = Field(None, description="Thermal intrinsics + distortion, when modelled.")
    color_lens: LensMeta | None = Field(None, description="Color intrinsics + distortion, when modelled.")
    rmse_px: float = Field(ge=0, description="Overall RMSE of the fit over the inlier corners, color px.")
    rmse_thermal_px: float | None = Field(
        None, ge=0, description="The same in thermal px (color corners mapped back), what max_rmse_px judges."
    )
    models: dict[str, ModelResiduals] = Field(
        default_factory=dict, description="Residuals of each mapping model over the same views."
    )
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

    @field_validator("homography")
    @classmethod
    def _three_by_three(cls, value: list[list[float]] | None) -> list[list[float]] | None:
        if value is not None and (len(value) != 3 or any(len(row) != 3 for row in value)):
            raise ValueError("homography must be 3 rows of 3 numbers")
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
        if (self.mapping == "homography") != (self.homography is not None):
            raise ValueError("homography is set exactly when mapping is homography")
        return self

    @field_validator("color_size", "thermal_size")
    @classmethod
    def _size(cls, value: list[int]) -> list[int]:
        if len(value) != 2 or any(v <= 0 for v in value):
            raise ValueError("size must be [width, height] with positive values")
        return value


@dataclass
class CalibrationReport:
    """How :func:`uwlpd.calib.calibrate` found a calibration (not stored).

    Attributes:
        views: every view, in order. found_color, found_thermal: views where each camera saw
            the board. used, rejected: views the fit kept and dropped as outliers.
        warnings: what the user should know (lens estimated from too few views, ...).
        corners_color, corners_thermal: view -> (cols * rows, 2) raw corners where each camera
            found the board (thermal in the color corners' order where both did).
        rmse_thermal_px: per view, the fit's residual (thermal px), once fitted.
        alone_rmse_thermal_px: per view, the residual of a map fitted to that view alone.
    """

    views: list[str] = field(default_factory=list)
    found_color: list[str] = field(default_factory=list)
    found_thermal: list[str] = field(default_factory=list)
    used: list[str] = field(default_factory=list)
    rejected: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    corners_color: dict[str, np.ndarray] = field(default_factory=dict)
    corners_thermal: dict[str, np.ndarray] = field(default_factory=dict)
    rmse_thermal_px: dict[str, float] = field(default_factory=dict)
    alone_rmse_thermal_px: dict[str, float] = field(default_factory=dict)

    @property
    def found_both(self) -> list[str]:
        """Views with the board in both cameras."""
        thermal = set(self.found_thermal)
        return [v for v in self.found_color if v in thermal]

    @property
    def missing(self) -> list[str]:
        """Views without the board in at least one camera."""
        both = set(self.found_both)
        return [v for v in self.views if v not in both]


@dataclass(eq=False)
class Calibration:
    """One calibration wherever it travels: what :func:`uwlpd.calib.calibrate`,
    :func:`uwlpd.calib.load_calibration` and ``Dataset.calibrations[...]`` return.

    Attributes:
        meta: the stored metadata. points_color, points_thermal: (N, 2) float32 raw corners of
            the views used (view after view, ``board.cols * board.rows`` each), or ``None``
            when they were not kept. report: how it was found, from ``calibrate`` only.
    """

    meta: CalibrationMeta
    points_color: np.ndarray | None = None
    points_thermal: np.ndarray | None = None
    report: CalibrationReport | None = None

    @property
    def id(self) -> str:
        """The calibration id."""
        return self.meta.calibration_id

    @property
    def affine(self) -> np.ndarray:
        """The (2, 3) thermal->color affine, float64 (at the reference depth with a parallax)."""
        return np.asarray(self.meta.affine, dtype=np.float64)

    @cached_property
    def map(self) -> ThermalMap:
        """The thermal -> color map the metadata describes (lenses, model, parallax)."""
        meta = self.meta
        parallax = None if meta.parallax_px_m is None else np.asarray(meta.parallax_px_m, np.float64)
        homography = None if meta.homography is None else np.asarray(meta.homography, np.float64)
        return ThermalMap(np.asarray(meta.affine, np.float64), parallax, meta.reference_depth_m, homography,
                          lens_or_none(meta.thermal_lens), lens_or_none(meta.color_lens))

    def view_points(self, view: str) -> tuple[np.ndarray, np.ndarray]:
        """(points_thermal, points_color) of one view used, each (cols * rows, 2).

        Raises:
            KeyError: the view was not used or the points were not kept.
        """
        n = self.meta.board.cols * self.meta.board.rows
        kept = self.points_color is not None and self.points_thermal is not None and len(self.points_color) > 0
        if not kept or view not in self.meta.frames_used:
            raise KeyError(f"calibration {self.id!r} keeps no corners of view {view!r}")
        assert self.points_color is not None and self.points_thermal is not None
        k = self.meta.frames_used.index(view)
        return self.points_thermal[k * n:(k + 1) * n], self.points_color[k * n:(k + 1) * n]
