"""``calibrate``: checkerboard views -> thermal-to-color affine (DESIGN.md, "Calibration")."""

from __future__ import annotations

import datetime as dt
import json
import os
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from uwlpd import __version__
from uwlpd.calib.detect import find_corners, orient_like, thermal_to_u8, to_gray_u8
from uwlpd.calib.fit import AffineFit, fit_frames
from uwlpd.calib.sources import BoardFrame, board_frames
from uwlpd.errors import CalibrationError
from uwlpd.meta.base import validate_model
from uwlpd.meta.calibration import BoardSpec, CalibrationMeta


class CalibrationParams(BaseModel):
    """Options of :func:`calibrate`, with their defaults."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    board: BoardSpec = Field(default_factory=BoardSpec, description="Inner corners of the board.")
    min_frames: int = Field(3, ge=1, description="Fewest views with the board in both cameras.")
    max_rmse_px: float = Field(
        2.0, gt=0, description="A fit worse than this overall RMSE (px) is an error, not a warning."
    )
    reject_factor: float = Field(3.0, gt=1, description="Frame outlier: RMSE > factor x median ...")
    reject_floor_px: float = Field(1.0, ge=0, description="... and > this many px.")
    every: int = Field(1, ge=1, description="Use every n-th frame of a recording.")
    parallax: bool = Field(
        True, description="Fit the parallax of the cameras' baseline too, where every view has depth at its "
        "corners and the boards' depths span at least min_depth_span_m."
    )
    min_depth_span_m: float = Field(
        0.08, gt=0, description="Smallest spread (max - min) of the views' board depths to fit the parallax, m."
    )


@dataclass(frozen=True)
class CalibrationResult:
    """A calibration: metadata, the corresponding corners it used, and the fit."""

    meta: CalibrationMeta
    points_color: np.ndarray
    points_thermal: np.ndarray
    fit: AffineFit
    frames_with_board: list[str]
    frames_without_board: list[str]


def detect_pair(frame: BoardFrame, board: BoardSpec) -> tuple[np.ndarray, np.ndarray] | None:
    """Corners in both images of a view, thermal reordered to correspond, or ``None``.

    The thermal image is normalized to 8 bits and inverted (a lit board's dark squares are
    warm); if the board is not found that way, the uninverted image is tried.
    """
    color = find_corners(to_gray_u8(frame.color), board)
    if color is None:
        return None
    for invert in (True, False):
        thermal = find_corners(thermal_to_u8(frame.thermal, invert=invert), board)
        if thermal is not None:
            return orient_like(thermal, color, board), color
    return None


def calibrate(
    frames: Iterable[BoardFrame], params: CalibrationParams | None = None, *, calibration_id: str = "calibration",
    source: str = "", progress: Callable[[], None] | None = None,
) -> CalibrationResult:
    """Fit the thermal -> color affine over every view where both cameras see the board.

    Raises:
        CalibrationError: fewer than ``min_frames`` views with a board (naming them), or an
            overall RMSE above ``max_rmse_px``.
    """
    params = params or CalibrationParams()
    found: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    inverse_depth: dict[str, np.ndarray | None] = {}
    missing: list[str] = []
    sizes: tuple[list[int], list[int]] | None = None
    for frame in frames:
        sizes = sizes or (
            [frame.color.shape[1], frame.color.shape[0]], [frame.thermal.shape[1], frame.thermal.shape[0]]
        )
        pair = detect_pair(frame, params.board)
        if pair is None:
            missing.append(frame.name)
        else:
            found[frame.name] = pair
            inverse_depth[frame.name] = corner_inverse_depth(frame.depth, pair[1])
        if progress is not None:
            progress()
    if sizes is None:
        raise CalibrationError(f"{source or 'calibration'}: no frames to calibrate from")
    if len(found) < params.min_frames:
        raise CalibrationError(
            f"{source}: the {params.board.cols}x{params.board.rows} board was found in both cameras in "
            f"{len(found)} of {len(found) + len(missing)} frames ({', '.join(found) or 'none'}); "
            f"at least {params.min_frames} are needed"
        )
    depths = _parallax_depths(inverse_depth, params)
    fit = fit_frames(found, reject_factor=params.reject_factor, reject_floor_px=params.reject_floor_px,
                     inverse_depth=depths)
    if not np.isfinite(fit.rmse_px) or fit.rmse_px > params.max_rmse_px:
        raise CalibrationError(
            f"{source}: the affine fit has RMSE {fit.rmse_px:.3f} px over {len(fit.used)} frames, above the "
            f"limit of {params.max_rmse_px} px (max_rmse_px); check the board size and the frames"
        )
    meta = validate_model(CalibrationMeta, {
        "calibration_id": calibration_id, "affine": fit.affine.tolist(), "rmse_px": fit.rmse_px,
        "parallax_px_m": None if fit.map.parallax is None else fit.map.parallax.tolist(),
        "reference_depth_m": fit.map.reference_depth_m,
        "frame_rmse_px": fit.frame_rmse_px, "frames_used": fit.used, "frames_rejected": fit.rejected,
        "board": params.board.model_dump(), "color_size": sizes[0], "thermal_size": sizes[1], "source": source,
        "uwlpd_version": __version__, "created": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }, "CalibrationMeta")
    pt = np.concatenate([found[n][0] for n in fit.used]).astype(np.float32)
    pc = np.concatenate([found[n][1] for n in fit.used]).astype(np.float32)
    return CalibrationResult(meta, pc, pt, fit, list(found), missing)


def corner_inverse_depth(depth_mm: np.ndarray | None, corners: np.ndarray, radius: int = 2) -> np.ndarray | None:
    """(N,) 1 / depth (1/m) at each color corner: the median reading of the (2r+1)^2 pixels around
    it; ``None`` without a depth image or where a corner has no reading near it."""
    if depth_mm is None:
        return None
    h, w = depth_mm.shape
    out = np.empty(len(corners))
    for i, (x, y) in enumerate(np.rint(corners).astype(int)):
        patch = depth_mm[max(y - radius, 0):y + radius + 1, max(x - radius, 0):x + radius + 1]
        readings = patch[patch > 0]
        if readings.size == 0 or not (0 <= x < w and 0 <= y < h):
            return None
        out[i] = 1000.0 / float(np.median(readings))
    return out


def _parallax_depths(inverse_depth: dict[str, np.ndarray | None],
                     params: CalibrationParams) -> dict[str, np.ndarray] | None:
    """The views' corner inverse depths when the parallax can be fitted from them, else ``None``."""
    if not params.parallax or any(v is None for v in inverse_depth.values()):
        return None
    depths = {name: v for name, v in inverse_depth.items() if v is not None}
    board_m = [1.0 / float(np.median(v)) for v in depths.values()]
    return depths if max(board_m) - min(board_m) >= params.min_depth_span_m else None


def calibration_id_for(path: str) -> str:
    """A valid calibration id from a recording or folder name."""
    stem = os.path.splitext(os.path.basename(os.path.normpath(path)))[0]
    cleaned = re.sub(r"[^A-Za-z0-9_.-]+", "-", stem).strip("-._") or "calibration"
    return cleaned[:128]


def calibrate_path(path: str, params: CalibrationParams | None = None,
                   progress: Callable[[], None] | None = None) -> CalibrationResult:
    """Calibrate from a board recording or a folder of image pairs."""
    params = params or CalibrationParams()
    return calibrate(board_frames(path, params.every), params, calibration_id=calibration_id_for(path),
                     source=os.path.basename(os.path.normpath(path)), progress=progress)


def save_calibration(result: CalibrationResult, path: str) -> list[str]:
    """Write ``path`` (CalibrationMeta JSON) and ``<stem>.points.npz`` (the corners) atomically."""
    stem = os.path.splitext(path)[0]
    points = f"{stem}.points.npz"
    tmp_json, tmp_npz = f"{path}.partial", f"{stem}.points.partial.npz"
    with open(tmp_json, "w", encoding="utf-8") as fh:
        json.dump(result.meta.model_dump(mode="json"), fh, indent=2)
    np.savez(tmp_npz, points_color=result.points_color, points_thermal=result.points_thermal)
    os.replace(tmp_npz, points)
    os.replace(tmp_json, path)
    return [path, points]


def load_calibration(path: str) -> tuple[CalibrationMeta, np.ndarray | None, np.ndarray | None]:
    """Read a calibration JSON (and its ``.points.npz`` when present)."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        raise CalibrationError(f"{path}: cannot read calibration JSON ({exc})") from None
    meta = validate_model(CalibrationMeta, data, f"calibration {path}")
    points = f"{os.path.splitext(path)[0]}.points.npz"
    if os.path.isfile(points):
        with np.load(points) as npz:
            return meta, npz["points_color"], npz["points_thermal"]
    return meta, None, None
