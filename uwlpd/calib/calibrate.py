"""``calibrate``: checkerboard views -> the thermal-to-color map (DESIGN.md, "Calibration").

Per view, both cameras are searched for the board (:mod:`uwlpd.calib.detect`); the lenses are
taken from the recording's CameraInfo or a camera file, or estimated from the views; the
corners are undistorted and the map fitted (:mod:`uwlpd.calib.fit`). Only color and thermal
images are needed: depth, where every view has it and the boards stand at several depths,
adds the parallax of the cameras' baseline.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import re
import warnings
import zipfile
from collections.abc import Iterable, Mapping
from typing import ClassVar, Literal

import numpy as np
from pydantic import ConfigDict, Field

from uwlpd import __version__
from uwlpd.calib.detect import find_corners, find_thermal_corners, orient_like, to_gray_u8
from uwlpd.calib.fit import MapFit, fit_frames, views_spread_px
from uwlpd.calib.lens import DISTORTION_LENGTHS, estimate_lens
from uwlpd.calib.sources import BoardFrame, board_frames
from uwlpd.errors import CalibrationError, CalibrationWarning
from uwlpd.meta.base import ParamsModel, validate_model
from uwlpd.meta.calibration import (
    MAPPINGS,
    BoardSpec,
    Calibration,
    CalibrationMeta,
    CalibrationReport,
    LensMeta,
    ModelResiduals,
)
from uwlpd.meta.geometry import Lens
from uwlpd.progress import Progress, ProgressTask
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS

DISAGREEMENT_FACTOR = 3.0
"""Views disagree when fits of single views put the board this many times further apart than a
single view's median residual (and further than the limit)."""

Camera = Literal["color", "thermal"]
CAMERAS: tuple[Camera, Camera] = ("color", "thermal")


class CalibrationParams(ParamsModel):
    """Options of :func:`calibrate`, with their defaults."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    what: ClassVar[str] = "calibration parameters"

    board: BoardSpec = Field(default_factory=BoardSpec, description="Inner corners of the board.")
    min_frames: int = Field(3, ge=1, description="Fewest views with the board in both cameras.")
    max_rmse_px: float = Field(
        2.0, gt=0, description="A fit worse than this overall RMSE, in thermal px, is an error, not a warning."
    )
    reject_factor: float = Field(3.0, gt=1, description="Frame outlier: RMSE > factor x median ...")
    reject_floor_px: float = Field(1.0, ge=0, description="... and > this many thermal px.")
    every: int = Field(1, ge=1, description="Use every n-th frame of a recording.")
    mapping: Literal["affine", "homography"] = Field(
        "affine", description="Mapping model ingest registers with: the paper's affine, or a homography."
    )
    estimate_lenses: tuple[Camera, ...] = Field(
        (), description="Cameras whose intrinsics and distortion are estimated from the board views."
    )
    camera_info: bool = Field(
        True, description="Use the lens of a recording's CameraInfo where it has distortion coefficients."
    )
    parallax: bool = Field(
        True, description="Fit the parallax of the cameras' baseline too, where every view has depth at its "
        "corners and the boards' depths span at least min_depth_span_m."
    )
    min_depth_span_m: float = Field(
        0.08, gt=0, description="Smallest spread (max - min) of the views' board depths to fit the parallax, m."
    )
    max_image_pixels: int = Field(
        DEFAULT_MAX_IMAGE_PIXELS, ge=1, description="Decoded-size limit of a recording's compressed images, px "
        "(checked in their headers before decoding; see open_recording)."
    )


def detect_view(frame: BoardFrame, board: BoardSpec) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Corners of the board in a view's color and thermal images (``None`` where not found).

    Thermal is tried in both polarities. A view from a recording (``frame.thorough`` false) is
    searched with the cheap detector first, and thoroughly only in a camera whose partner
    found the board, so frames without a board cost little.
    """
    color = find_corners(to_gray_u8(frame.color), board, thorough=frame.thorough)
    thermal = find_thermal_corners(frame.thermal, board, thorough=frame.thorough or color is not None)
    if color is None and thermal is not None and not frame.thorough:
        color = find_corners(to_gray_u8(frame.color), board, thorough=True)
    if color is not None and thermal is not None:
        thermal = orient_like(thermal, color, board)
    return color, thermal


def calibrate(
    frames: Iterable[BoardFrame], params: CalibrationParams | None = None, *, calibration_id: str = "calibration",
    source: str = "", lenses: Mapping[str, LensMeta] | None = None, progress: Progress | None = None,
) -> Calibration:
    """Fit the thermal -> color map over every view where both cameras see the board.

    Args:
        lenses: ``{"color": ..., "thermal": ...}`` lenses given by the user (camera files).
            A camera's lens is, in this order: estimated from the views when
            ``params.estimate_lenses`` names it (asking for that and giving a file is an error),
            the given one, the recording's CameraInfo when it has distortion, or none.
        progress: gets a ``"calibrate"`` task in views: ``total`` unknown until every view is
            read (then one last event sets it), each event naming the view just searched.

    Raises:
        CalibrationError: fewer than ``min_frames`` views with a board in both cameras (saying
            how many views each camera found it in), views that disagree, or an overall RMSE
            above ``max_rmse_px`` thermal px.
    """
    params = params or CalibrationParams()
    where = source or "calibration"
    report = CalibrationReport()
    corners: dict[Camera, dict[str, np.ndarray]] = {"color": {}, "thermal": {}}
    depths: dict[str, np.ndarray | None] = {}
    sizes: dict[Camera, tuple[int, int]] = {}
    infos: dict[str, LensMeta] = {}
    counter = ProgressTask(progress, "calibrate", None, "view")
    for frame in frames:
        here: dict[Camera, tuple[int, int]] = {"color": _size(frame.color), "thermal": _size(frame.thermal)}
        sizes = sizes or here
        if here != sizes:
            raise CalibrationError(
                f"{where}: view {frame.name} is {_sizes(here)} but the first view was {_sizes(sizes)}; every view "
                "of a calibration must come from the same two cameras at the same sizes"
            )
        infos = infos or (_camera_info_lenses(frame) if params.camera_info else {})
        report.views.append(frame.name)
        found = detect_view(frame, params.board)
        for camera, points in zip(CAMERAS, found, strict=True):
            if points is not None:
                corners[camera][frame.name] = points
                (report.found_color if camera == "color" else report.found_thermal).append(frame.name)
        if found[0] is not None and found[1] is not None:
            depths[frame.name] = corner_inverse_depth(frame.depth, found[0])
        counter.advance(item=frame.name)
    counter.finish()
    if not sizes:
        raise CalibrationError(f"{where}: no frames to calibrate from")
    report.corners_color, report.corners_thermal = corners["color"], corners["thermal"]
    both = report.found_both
    if len(both) < params.min_frames:
        raise _failed(_not_found_message(where, params, report), report)
    chosen = _lenses(params, {**infos, **(lenses or {})}, corners, sizes, report)
    undistorted = {name: (_undistort(chosen.get("thermal"), corners["thermal"][name]),
                          _undistort(chosen.get("color"), corners["color"][name])) for name in both}
    inverse_depth = _parallax_depths({n: depths[n] for n in both}, params)
    fits = {m: fit_frames(undistorted, mapping=m, reject_factor=params.reject_factor,
                          reject_floor_px=params.reject_floor_px, inverse_depth=inverse_depth) for m in MAPPINGS}
    fit = fits[params.mapping]
    report.alone_rmse_thermal_px = {n: fit_frames({n: v}, mapping=params.mapping).rmse_thermal_px
                                    for n, v in undistorted.items()}
    if not np.isfinite(fit.rmse_thermal_px) or fit.rmse_thermal_px > params.max_rmse_px:
        raise _failed(_poor_fit_message(where, params, fit, {n: undistorted[n] for n in fit.used}, report), report)
    report.used, report.rejected = fit.used, fit.rejected
    report.rmse_thermal_px = dict(fit.frame_rmse_thermal_px)
    for message in report.warnings:
        warnings.warn(f"{where}: {message}", CalibrationWarning, stacklevel=2)
    meta = _meta(params, fit, fits, chosen, sizes, calibration_id, source)
    pt = np.concatenate([corners["thermal"][n] for n in fit.used]).astype(np.float32)
    pc = np.concatenate([corners["color"][n] for n in fit.used]).astype(np.float32)
    return Calibration(meta, pc, pt, report)


def _failed(message: str, report: CalibrationReport) -> CalibrationError:
    """The error, carrying what was found (``.report``) so that a caller can still draw the views."""
    error = CalibrationError(message)
    error.report = report
    return error


def _size(image: np.ndarray) -> tuple[int, int]:
    return int(image.shape[1]), int(image.shape[0])


def _sizes(sizes: Mapping[Camera, tuple[int, int]]) -> str:
    return ", ".join(f"{camera} {w}x{h}" for camera, (w, h) in sizes.items())


def _camera_info_lenses(frame: BoardFrame) -> dict[str, LensMeta]:
    """Lenses of a recording's CameraInfo messages, where they have distortion.

    Raises:
        CalibrationError: a CameraInfo with a distortion OpenCV's model cannot take.
    """
    out = {}
    for camera, model in (("color", frame.color_camera), ("thermal", frame.thermal_camera)):
        if model is not None and any(model.distortion):
            if len(model.distortion) not in DISTORTION_LENGTHS:
                raise CalibrationError(
                    f"the {camera} CameraInfo has {len(model.distortion)} distortion coefficients; OpenCV's model "
                    f"takes {', '.join(map(str, DISTORTION_LENGTHS))} (--ignore-camera-info leaves it out)"
                )
            out[camera] = LensMeta(**model.model_dump(), source="camera_info")
    return out


def _lenses(params: CalibrationParams, given: Mapping[str, LensMeta], corners: Mapping[Camera, dict[str, np.ndarray]],
            sizes: Mapping[Camera, tuple[int, int]], report: CalibrationReport) -> dict[str, LensMeta]:
    chosen = dict(given)
    for camera in params.estimate_lenses:
        if camera in given and given[camera].source == "file":
            raise CalibrationError(
                f"the {camera} lens is given by a camera file and asked to be estimated; choose one"
            )
        views = list(corners[camera].values())
        lens, notes = estimate_lens(views, params.board, sizes[camera], camera)
        chosen[camera] = lens
        report.warnings += notes
    for camera in CAMERAS:
        model = chosen.get(camera)
        if model is not None and (model.width, model.height) != sizes[camera]:
            raise CalibrationError(
                f"the {camera} lens ({model.source}) is for {model.width}x{model.height} images, the views are "
                f"{sizes[camera][0]}x{sizes[camera][1]}"
            )
    return chosen


def _undistort(lens: LensMeta | None, points: np.ndarray) -> np.ndarray:
    return np.asarray(points, np.float64) if lens is None else Lens.from_model(lens).undistort(points)


def _not_found_message(where: str, params: CalibrationParams, report: CalibrationReport) -> str:
    n = len(report.views)
    board = f"{params.board.cols}x{params.board.rows}"
    parts = []
    for camera, found in (("color", report.found_color), ("thermal", report.found_thermal)):
        missed = [v for v in report.views if v not in set(found)]
        detail = f" (not in {_names(missed)})" if missed and len(found) else ""
        parts.append(f"{camera} in {len(found)} of {n} views{detail}")
    both = report.found_both
    return (
        f"{where}: the {board} board was found in {' and '.join(parts)}; in both cameras in {len(both)} of {n} "
        f"views ({_names(both) or 'none'}); at least {params.min_frames} are needed. Check --board (inner corners, "
        "COLSxROWS) and that the board is heated so that the thermal camera sees it"
    )


def _names(names: list[str], limit: int = 8) -> str:
    return ", ".join(names[:limit]) + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _poor_fit_message(where: str, params: CalibrationParams, fit: MapFit,
                      views: Mapping[str, tuple[np.ndarray, np.ndarray]], report: CalibrationReport) -> str:
    head = (f"{where}: the board was found in both cameras in {len(report.found_both)} of {len(report.views)} "
            f"views, but the {params.mapping} fit has RMSE {fit.rmse_thermal_px:.2f} thermal px "
            f"({fit.rmse_px:.2f} color px) over {len(fit.used)} views, above the limit of {params.max_rmse_px} "
            "thermal px (--max-rmse)")
    alone = {n: report.alone_rmse_thermal_px[n] for n in views}
    spread, a, b = views_spread_px(views, params.mapping) if len(views) > 1 else (0.0, "", "")
    if spread > max(params.max_rmse_px, DISAGREEMENT_FACTOR * float(np.median(list(alone.values())))):
        return (f"{head}. The views disagree: fitted alone, each view fits to {min(alone.values()):.2f}-"
                f"{max(alone.values()):.2f} thermal px, but views {a} and {b} put the board {spread:.1f} thermal px "
                "apart. Boards at different depths need depth images (for the parallax) or must be calibrated at "
                "one depth; unsynchronised cameras need views held still")
    worst = max(alone, key=lambda n: alone[n])
    return (f"{head}; fitted alone the views fit to {min(alone.values()):.2f}-{alone[worst]:.2f} thermal px "
            f"(worst {worst}). Check the board size, the lens (--estimate-lens, --thermal-camera) and the mapping "
            "(--mapping homography)")


def _meta(params: CalibrationParams, fit: MapFit, fits: Mapping[str, MapFit], lenses: Mapping[str, LensMeta],
          sizes: Mapping[Camera, tuple[int, int]], calibration_id: str, source: str) -> CalibrationMeta:
    def residuals(f: MapFit) -> dict[str, object]:
        return {"rmse_px": f.rmse_px, "rmse_thermal_px": f.rmse_thermal_px,
                "frame_rmse_px": dict(f.frame_rmse_px), "frame_rmse_thermal_px": dict(f.frame_rmse_thermal_px)}

    thermal_map = fit.map
    meta: CalibrationMeta = validate_model(CalibrationMeta, {
        "calibration_id": calibration_id, "affine": thermal_map.affine.tolist(), "mapping": params.mapping,
        "homography": None if thermal_map.homography is None else thermal_map.homography.tolist(),
        "thermal_lens": lenses.get("thermal"), "color_lens": lenses.get("color"),
        "rmse_px": fit.rmse_px, "rmse_thermal_px": fit.rmse_thermal_px,
        "models": {m: ModelResiduals.model_validate(residuals(f)) for m, f in fits.items()},
        "parallax_px_m": None if thermal_map.parallax is None else thermal_map.parallax.tolist(),
        "reference_depth_m": thermal_map.reference_depth_m,
        "frame_rmse_px": fit.frame_rmse_px, "frames_used": fit.used, "frames_rejected": fit.rejected,
        "board": params.board.model_dump(), "color_size": list(sizes["color"]),
        "thermal_size": list(sizes["thermal"]), "source": source, "uwlpd_version": __version__,
        "created": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }, "CalibrationMeta")
    return meta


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


def calibrate_path(path: str, params: CalibrationParams | None = None, *,
                   topics: Mapping[str, str | None] | None = None, lenses: Mapping[str, LensMeta] | None = None,
                   progress: Progress | None = None) -> Calibration:
    """Calibrate from a board recording or a folder of image pairs.

    Args:
        topics: ``{"color": ..., "thermal": ..., "depth": ...}`` topic overrides for a recording.
        lenses: lenses given by the user, by camera.
        progress: a ``"calibrate"`` task in views, as in :func:`calibrate`.
    """
    params = params or CalibrationParams()
    frames = board_frames(path, params.every, topics, params.max_image_pixels)
    return calibrate(frames, params, calibration_id=calibration_id_for(path),
                     source=os.path.basename(os.path.normpath(path)), lenses=lenses, progress=progress)


def save_calibration(calibration: Calibration, path: str) -> list[str]:
    """Write ``path`` (CalibrationMeta JSON) and ``<stem>.points.npz`` (the corners) atomically,
    creating missing folders."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot create the folder {folder} ({exc.strerror})") from None
    stem = os.path.splitext(path)[0]
    points = f"{stem}.points.npz"
    tag = f"{os.getpid()}.partial"  # two runs writing the same file never share a temporary name
    tmp_json, tmp_npz = f"{path}.{tag}", f"{stem}.points.{tag}.npz"
    pc, pt = calibration.points_color, calibration.points_thermal
    keep_points = pc is not None and pt is not None
    try:
        with open(tmp_json, "w", encoding="utf-8") as fh:
            json.dump(calibration.meta.model_dump(mode="json"), fh, indent=2)
        if keep_points:
            np.savez(tmp_npz, points_color=np.asarray(pc), points_thermal=np.asarray(pt))
            os.replace(tmp_npz, points)
        elif os.path.exists(points):  # an older calibration's corners must not pair with this one
            os.remove(points)
        os.replace(tmp_json, path)
    except OSError as exc:
        for leftover in (tmp_json, tmp_npz):
            if os.path.exists(leftover):
                os.remove(leftover)
        raise CalibrationError(f"{path}: cannot write the calibration ({exc.strerror})") from None
    return [path, points] if keep_points else [path]


def load_calibration(path: str) -> Calibration:
    """Read a calibration JSON (and its ``.points.npz`` when present)."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:  # ValueError: not JSON, or not UTF-8
        raise CalibrationError(f"{path}: cannot read calibration JSON ({exc})") from None
    meta: CalibrationMeta = validate_model(CalibrationMeta, data, f"calibration {path}")
    points = f"{os.path.splitext(path)[0]}.points.npz"
    if not os.path.isfile(points):
        return Calibration(meta)
    try:
        with np.load(points) as npz:
            pc, pt = np.asarray(npz["points_color"]), np.asarray(npz["points_thermal"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise CalibrationError(f"{points}: not a readable corner file ({exc})") from None
    expected = (len(meta.frames_used) * meta.board.cols * meta.board.rows, 2)
    if pc.shape != expected or pt.shape != expected:
        raise CalibrationError(
            f"{points}: corners {pc.shape} / {pt.shape} do not belong to {path} ({len(meta.frames_used)} views of "
            f"{meta.board.cols}x{meta.board.rows} corners make {expected}); recalibrate or remove the file"
        )
    return Calibration(meta, pc, pt)
