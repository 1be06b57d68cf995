"""A contact sheet of a synthetic trial: color, depth, thermal and the true visible-liquid mask."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from uwlpd.errors import SynthError
from uwlpd.synth.robot import RobotTrialParams, TrialRenderer
from uwlpd.synth.sensors import counts_to_celsius
from uwlpd.viz.images import write_png

U8 = NDArray[np.uint8]
COLUMNS = ("color", "depth", "thermal", "true liquid")


def _depth_vis(depth_mm: NDArray[np.uint16]) -> U8:
    d = depth_mm.astype(np.float32)
    vis = cv2.applyColorMap(np.clip((d - 350.0) / 900.0 * 255.0, 0, 255).astype(np.uint8), cv2.COLORMAP_TURBO)
    vis[depth_mm == 0] = 0
    return np.asarray(vis[..., ::-1])


def _thermal_vis(counts: NDArray[np.uint16], size: tuple[int, int]) -> U8:
    temp_c = counts_to_celsius(counts)
    vis = cv2.applyColorMap(
        np.clip((temp_c - 18.0) / 42.0 * 255.0, 0, 255).astype(np.uint8), cv2.COLORMAP_INFERNO
    )
    return np.asarray(cv2.resize(vis, size, interpolation=cv2.INTER_AREA)[..., ::-1])


def _mask_vis(rgb: U8, mask: NDArray[np.bool_]) -> U8:
    out = (rgb.astype(np.float32) * 0.35).astype(np.uint8)
    out[mask] = (40, 170, 255)
    return out


def contact_sheet(params: RobotTrialParams, frame_indices: list[int], width_px: int = 320) -> U8:
    """Render the chosen nominal frames of a trial into one RGB image.

    Args:
        params: the trial.
        frame_indices: nominal frames, one row each (dropped frames are skipped).
        width_px: width of each tile, px.

    Returns:
        (rows * h, 4 * width_px, 3) uint8 RGB contact sheet, one row per frame and the columns
        color, depth (0 = black), thermal (own camera, resized) and the true visible liquid.
    """
    renderer = TrialRenderer(params)
    rows = []
    for k in frame_indices:
        if not 0 <= k < params.frames:
            raise SynthError(f"frame {k} is outside the trial's {params.frames} frames")
        fs = renderer.frame(k)
        if fs.rgb is None or fs.depth_mm is None or fs.thermal is None or fs.liquid is None:
            continue
        h, w = fs.rgb.shape[:2]
        tiles = [
            fs.rgb,
            _depth_vis(fs.depth_mm),
            _thermal_vis(fs.thermal, (w, h)),
            _mask_vis(fs.rgb, fs.liquid),
        ]
        th = round(h * width_px / w)
        size = (width_px, th)
        tiles = [np.asarray(cv2.resize(t, size, interpolation=cv2.INTER_AREA), np.uint8) for t in tiles]
        for name, tile in zip(COLUMNS, tiles, strict=True):
            cv2.putText(
                tile, f"{name}  t={k / 30:.1f}s", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1
            )
        rows.append(np.hstack(tiles))
    if not rows:
        raise SynthError("no frame to show: every chosen frame was dropped")
    return np.vstack(rows)


def write_contact_sheet(path: Path, params: RobotTrialParams, frame_indices: list[int] | None = None) -> Path:
    """Write :func:`contact_sheet` as a PNG; default frames spread over the trial.

    Raises:
        SynthError: a frame is outside the trial, or every chosen frame was dropped.
        ImageWriteError: the PNG could not be written.
    """
    if frame_indices is None:
        n = params.frames
        frame_indices = [int(n * f) for f in (0.05, 0.3, 0.5, 0.8)]
    sheet = contact_sheet(params, frame_indices)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_png(path, sheet, compression=9)  # docs/images holds one: small beats fast
    return path
