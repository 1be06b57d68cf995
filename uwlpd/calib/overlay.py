"""A calibration to look at: thermal edges registered over the color image."""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.calib.calibrate import CalibrationResult
from uwlpd.calib.detect import thermal_to_u8, to_gray_u8
from uwlpd.calib.fit import apply_affine
from uwlpd.calib.register import register
from uwlpd.calib.sources import board_frames
from uwlpd.show import write_png


def overlay_image(color: np.ndarray, thermal: np.ndarray, affine: np.ndarray,
                  corners_color: np.ndarray | None = None, corners_thermal: np.ndarray | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB: dimmed color, registered thermal edges in red, corners marked.

    Color corners are green circles, mapped thermal corners red crosses: they coincide when the
    calibration is right.
    """
    gray = to_gray_u8(color)
    base = cv2.cvtColor(gray // 2 + 64, cv2.COLOR_GRAY2RGB)
    warped = register(thermal_to_u8(thermal, invert=False).astype(np.float32), affine, (gray.shape[1], gray.shape[0]))
    edges = cv2.Canny(np.clip(warped, 0, 255).astype(np.uint8), 40, 120).astype(bool)
    base[edges] = (255, 40, 40)
    if corners_color is not None:
        for x, y in corners_color:
            cv2.circle(base, (round(float(x)), round(float(y))), 4, (40, 255, 40), 1, cv2.LINE_AA)
    if corners_thermal is not None:
        for x, y in apply_affine(affine, corners_thermal):
            cv2.drawMarker(base, (round(float(x)), round(float(y))), (255, 60, 60), cv2.MARKER_CROSS, 7, 1)
    return base


def write_overlay(source: str, result: CalibrationResult, path: str, every: int = 1) -> None:
    """Overlay PNG of the used frame with the median RMSE."""
    used = sorted(result.fit.used, key=lambda n: result.fit.frame_rmse_px[n])
    pick = used[len(used) // 2]
    per_frame = len(result.points_color) // max(len(result.fit.used), 1)
    k = result.fit.used.index(pick)
    for frame in board_frames(source, every):
        if frame.name == pick:
            image = overlay_image(frame.color, frame.thermal, np.asarray(result.meta.affine),
                                  result.points_color[k * per_frame:(k + 1) * per_frame],
                                  result.points_thermal[k * per_frame:(k + 1) * per_frame])
            write_png(path, image)
            return
