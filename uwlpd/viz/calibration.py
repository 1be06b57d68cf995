"""Pictures of a calibration: the overlay (thermal edges registered over color) and the detection
sheet (every view, corners drawn, misses marked, per-view residual)."""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from uwlpd.calib.detect import thermal_to_u8, to_gray_u8
from uwlpd.calib.register import register
from uwlpd.calib.sources import BoardFrame, board_frames
from uwlpd.meta.calibration import Calibration, CalibrationReport
from uwlpd.meta.geometry import ThermalMap
from uwlpd.viz.images import write_png

OVERLAY_MAX_PX = 2048
"""Longer side of the overlay PNG at most, px (larger color images are shrunk)."""
TILE_PX = 360
"""Longer side of each image on the detection sheet, px."""
_GREEN, _RED, _AMBER, _WHITE = (40, 220, 40), (235, 50, 50), (240, 170, 30), (255, 255, 255)


def overlay_image(color: np.ndarray, thermal: np.ndarray, thermal_map: ThermalMap | np.ndarray,
                  corners_color: np.ndarray | None = None, corners_thermal: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB: dimmed color, registered thermal edges in red, corners marked.

    Color corners are green circles, mapped thermal corners red crosses: they coincide when the
    calibration is right.
    """
    mapping = thermal_map if isinstance(thermal_map, ThermalMap) else ThermalMap(np.asarray(thermal_map, np.float64))
    gray = to_gray_u8(color)
    base = cv2.cvtColor(gray // 2 + 64, cv2.COLOR_GRAY2RGB)
    # edges found at the thermal camera's own resolution, then registered: sharp at any color size
    thermal_edges = cv2.Canny(cv2.GaussianBlur(thermal_to_u8(thermal, invert=False), (0, 0), 1.0), 30, 90)
    warped = register(thermal_edges.astype(np.float32), mapping, (gray.shape[1], gray.shape[0]))
    thick = max(1, round(max(gray.shape) / 900))
    edges = warped > 40.0
    if thick > 1:
        edges = cv2.dilate(edges.view(np.uint8), np.ones((thick, thick), np.uint8)).astype(bool)
    base[edges] = _RED
    radius = max(4, 4 * thick)
    if corners_color is not None:
        for x, y in corners_color:
            cv2.circle(base, (round(float(x)), round(float(y))), radius, _GREEN, thick, cv2.LINE_AA)
    if corners_thermal is not None:
        for x, y in mapping.to_color(corners_thermal):
            cv2.drawMarker(base, (round(float(x)), round(float(y))), (255, 60, 60), cv2.MARKER_CROSS,
                           2 * radius - 1, thick)
    return base


def write_pictures(source: str, calibration: Calibration, overlay_path: str, sheet_path: str | None = None,
                   every: int = 1, topics: Mapping[str, str | None] | None = None) -> None:
    """Write the overlay of the used view with the median residual and, if asked (and the
    calibration has its report), the detection sheet, reading the views of ``source`` again."""
    meta = calibration.meta
    residuals = meta.models[meta.mapping].frame_rmse_thermal_px if meta.mapping in meta.models else {}
    used = sorted(meta.frames_used, key=lambda n: residuals.get(n, meta.frame_rmse_px.get(n, 0.0)))
    pick = used[len(used) // 2] if used else None
    report = calibration.report if sheet_path is not None else None
    tiles = []
    for frame in board_frames(source, every, topics):
        if frame.name == pick:
            pt, pc = calibration.view_points(pick)
            write_png(overlay_path, _at_most(overlay_image(frame.color, frame.thermal, calibration.map, pc, pt)))
        if report is not None:
            tiles.append(_tile(frame, report))
    if sheet_path is not None and tiles:
        write_png(sheet_path, _grid(tiles))


def write_sheet(source: str, report: CalibrationReport, path: str, every: int = 1,
                topics: Mapping[str, str | None] | None = None) -> None:
    """Write the detection sheet of a calibration's views (also of one that failed)."""
    tiles = [_tile(frame, report) for frame in board_frames(source, every, topics)]
    if tiles:
        write_png(path, _grid(tiles))


def _at_most(image: np.ndarray, side: int = OVERLAY_MAX_PX) -> np.ndarray:
    scale = side / max(image.shape[:2])
    if scale >= 1.0:
        return image
    size = (round(image.shape[1] * scale), round(image.shape[0] * scale))
    return np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA))


def _thumb(image: np.ndarray, thermal: bool) -> tuple[np.ndarray, float]:
    gray = thermal_to_u8(image, invert=False) if thermal else to_gray_u8(image)
    scale = TILE_PX / max(gray.shape)
    small = cv2.resize(gray, (round(gray.shape[1] * scale), round(gray.shape[0] * scale)), interpolation=cv2.INTER_AREA)
    if thermal:
        rgb = cv2.applyColorMap(small, cv2.COLORMAP_INFERNO)[..., ::-1]
    else:
        rgb = cv2.cvtColor(small, cv2.COLOR_GRAY2RGB)
    return np.ascontiguousarray(rgb), scale


def _draw(image: np.ndarray, corners: np.ndarray | None, scale: float) -> None:
    """Corners as a polyline from the first (a circle) so the order shows, or a cross when missed."""
    h, w = image.shape[:2]
    if corners is None:
        cv2.line(image, (0, 0), (w - 1, h - 1), _RED, 3, cv2.LINE_AA)
        cv2.line(image, (w - 1, 0), (0, h - 1), _RED, 3, cv2.LINE_AA)
        cv2.putText(image, "no board", (w // 2 - 52, h // 2 + 8), cv2.FONT_HERSHEY_SIMPLEX, 0.8, _WHITE, 2, cv2.LINE_AA)
        return
    pts = np.rint((np.asarray(corners) + 0.5) * scale - 0.5).astype(np.int32)
    cv2.polylines(image, [pts.reshape(-1, 1, 2)], False, _GREEN, 1, cv2.LINE_AA)
    for x, y in pts:
        cv2.circle(image, (int(x), int(y)), 2, _GREEN, -1, cv2.LINE_AA)
    cv2.circle(image, (int(pts[0][0]), int(pts[0][1])), 6, _AMBER, 2, cv2.LINE_AA)


def _tile(frame: BoardFrame, report: CalibrationReport) -> np.ndarray:
    name = frame.name
    color, sc = _thumb(frame.color, thermal=False)
    thermal, st = _thumb(frame.thermal, thermal=True)
    _draw(color, report.corners_color.get(name), sc)
    _draw(thermal, report.corners_thermal.get(name), st)
    height = max(color.shape[0], thermal.shape[0])
    pad = [np.pad(im, ((0, height - im.shape[0]), (0, 4), (0, 0))) for im in (color, thermal)]
    body = np.concatenate(pad, axis=1)
    caption = np.full((30, body.shape[1], 3), 32, np.uint8)
    status, tint = _status(name, report)
    cv2.putText(caption, f"{name}: {status}", (6, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.55, tint, 1, cv2.LINE_AA)
    return np.concatenate([caption, body], axis=0)


def _status(name: str, report: CalibrationReport) -> tuple[str, tuple[int, int, int]]:
    """A view's caption and its colour: used (green), rejected (amber), board in both cameras but
    no fit written (amber, with the view's own residual), or missed (red)."""
    if name in report.used:
        return f"used, {report.rmse_thermal_px.get(name, float('nan')):.2f} thermal px", _GREEN
    if name in report.rejected:
        return f"rejected, {report.rmse_thermal_px.get(name, float('nan')):.2f} thermal px", _AMBER
    if name in report.alone_rmse_thermal_px:
        return f"board in both; alone {report.alone_rmse_thermal_px[name]:.2f} thermal px", _AMBER
    seen = [c for c, found in (("color", report.found_color), ("thermal", report.found_thermal)) if name in found]
    return ("board in " + seen[0] + " only" if seen else "no board in either camera"), _RED


def _grid(tiles: list[np.ndarray], columns: int = 3) -> np.ndarray:
    h = max(t.shape[0] for t in tiles)
    w = max(t.shape[1] for t in tiles)
    cols = min(columns, len(tiles))
    rows = -(-len(tiles) // cols)
    sheet = np.full((rows * (h + 8) + 8, cols * (w + 8) + 8, 3), 16, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        y, x = 8 + r * (h + 8), 8 + c * (w + 8)
        sheet[y:y + tile.shape[0], x:x + tile.shape[1]] = tile
    return sheet


def stored_views_sheet(calibration: Calibration, residual_scale: float = 10.0) -> np.ndarray | None:
    """(H, W, 3) uint8 RGB: the corners of every view a stored calibration kept, one tile each.

    A dataset keeps a calibration's corners, not its board images, so each tile is the color
    frame's area (dark): color corners as green dots, the thermal corners mapped by the
    calibration as red crosses (at the view's depth fitted from its corners, when the calibration
    has a parallax), and each residual drawn ``residual_scale`` times longer in amber
    so that sub-pixel errors show. The caption gives the view's residual. ``None``: no corners kept.
    """
    meta = calibration.meta
    views = [v for v in meta.frames_used if _has_points(calibration, v)]
    if not views:
        return None
    width, height = meta.color_size
    scale = TILE_PX / max(width, height)
    size = (round(width * scale), round(height * scale))
    residuals = meta.models[meta.mapping].frame_rmse_thermal_px if meta.mapping in meta.models else {}
    tiles = []
    for view in views:
        pt, pc = calibration.view_points(view)
        mapped, depth_m = mapped_corners(calibration, pt, pc)
        body = np.full((size[1], size[0], 3), 40, np.uint8)
        for (xc, yc), (xm, ym) in zip(pc * scale, mapped * scale, strict=True):
            tip = (xc + residual_scale * (xm - xc), yc + residual_scale * (ym - yc))
            cv2.line(body, (round(xc), round(yc)), (round(tip[0]), round(tip[1])), _AMBER, 1, cv2.LINE_AA)
            cv2.circle(body, (round(xc), round(yc)), 2, _GREEN, -1, cv2.LINE_AA)
            cv2.drawMarker(body, (round(xm), round(ym)), (255, 60, 60), cv2.MARKER_CROSS, 6, 1)
        caption = np.full((30, size[0], 3), 32, np.uint8)
        rmse = residuals.get(view, meta.frame_rmse_px.get(view))
        text = f"{view}: {rmse:.2f} {'thermal ' if view in residuals else ''}px" if rmse is not None else view
        text += f" at {depth_m:.2f} m" if depth_m is not None else ""
        cv2.putText(caption, text, (6, 21), cv2.FONT_HERSHEY_SIMPLEX, 0.5, _WHITE, 1, cv2.LINE_AA)
        tiles.append(np.concatenate([caption, body], axis=0))
    return _grid(tiles, columns=4)


def _has_points(calibration: Calibration, view: str) -> bool:
    try:
        calibration.view_points(view)
    except KeyError:
        return False
    return True


def mapped_corners(calibration: Calibration, points_thermal: np.ndarray,
                   points_color: np.ndarray) -> tuple[np.ndarray, float | None]:
    """One view's thermal corners mapped to color, and the depth (m) they were mapped at.

    With a parallax the map depends on depth, which a dataset does not keep per view: the
    view's inverse depth is fitted by least squares from its corners (the shift along the
    parallax vector that best explains the residuals), as one board pose is at one depth.
    Without a parallax the depth is ``None``.
    """
    mapping = calibration.map
    mapped = mapping.to_color(points_thermal)
    if mapping.parallax is None or mapping.reference_depth_m is None:
        return mapped, None
    s = np.asarray(mapping.parallax, np.float64)
    shift = float(((np.asarray(points_color, np.float64) - mapped) @ s).mean() / max(float(s @ s), 1e-12))
    inverse_depth = shift + 1.0 / mapping.reference_depth_m
    if inverse_depth <= 0:
        return mapped, None
    return mapping.to_color(points_thermal, np.full(len(points_thermal), inverse_depth)), 1.0 / inverse_depth
