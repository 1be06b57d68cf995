"""Pictures of a trial frame: color with the liquid mask, depth, registered thermal, side by side."""

from __future__ import annotations

import os

import cv2
import numpy as np

from uwlpd.calib.register import BoxRegistration, register
from uwlpd.errors import FrameIndexError
from uwlpd.meta.geometry import ThermalMap
from uwlpd.store.dataset import Dataset, Trial
from uwlpd.viz.images import colorize, label, overlay_mask, write_png


def frame_index(trial: Trial, frame: int) -> int:
    """The frame ``frame`` names, in ``0..T-1``: negative indices count from the end.

    Raises:
        FrameIndexError: ``frame`` is outside ``-T..T-1`` (the message names the trial and its length).
    """
    n = len(trial)
    if not -n <= frame < n:
        raise FrameIndexError(f"trial {trial.id!r} has {n} frames (0..{n - 1}, or -{n}..-1 from the end); "
                              f"frame {frame} does not exist")
    return frame % n


def trial_panel(dataset: Dataset, trial: Trial, frame: int) -> np.ndarray:
    """(H, 3W, 3) uint8 RGB: color + liquid mask | depth | thermal registered to color.

    Raises:
        FrameIndexError: ``frame`` is outside ``-T..T-1``.
    """
    index = frame_index(trial, frame)
    color = trial.color[index]
    panels = [label(overlay_mask(color, trial.labels.liquid[index]), f"{trial.id}  frame {index}")]
    if "depth" in trial.arrays:
        depth = trial.depth[index]
        seen = depth > 0
        lo, hi = (np.percentile(depth[seen], [2, 98]) if seen.any() else (0, 1))
        panels.append(label(colorize(depth, seen, float(lo), float(hi), cv2.COLORMAP_VIRIDIS), "depth"))
    if "thermal" in trial.arrays and trial.meta.calibration_id in dataset.calibration_ids:
        thermal_map = dataset.calibrations[trial.meta.calibration_id].map
        panels.append(_thermal_panel(trial, index, color, thermal_map))
    return np.concatenate(panels, axis=1)


def thermal_on_color(trial: Trial, index: int, thermal_map: ThermalMap) -> np.ndarray:
    """One thermal frame registered to the color image: (H, W) float32, deg C, or raw counts
    where the trial's radiometry is relative; each pixel at its own depth where the calibration
    has its parallax and the trial has depth (else at the calibration's reference depth)."""
    relative = not trial.thermal_radiometry.has_temperature
    thermal = np.asarray(trial.thermal[index], np.float32) if relative else np.asarray(trial.thermal_c(index))
    height, width = trial.color.shape[1:3]
    if thermal_map.parallax is not None and "depth" in trial.arrays:
        values = BoxRegistration(thermal, trial.depth[index], thermal_map, (0, 0, width, height)).values
    else:
        values = register(thermal, thermal_map, (width, height))
    return np.asarray(values, np.float32)


def _thermal_panel(trial: Trial, index: int, color: np.ndarray, thermal_map: ThermalMap) -> np.ndarray:
    relative = not trial.thermal_radiometry.has_temperature  # counts only: shown as counts
    temps = thermal_on_color(trial, index, thermal_map)
    valid = trial.labels["valid"][index] if "valid" in trial.labels else np.ones(temps.shape, bool)
    lo, hi = np.percentile(temps[valid.astype(bool)], [1, 99.9]) if valid.any() else (0.0, 1.0)
    return label(colorize(temps, valid, float(lo), float(hi), cv2.COLORMAP_INFERNO),
                 f"thermal {lo:.0f}-{hi:.0f} {'counts' if relative else 'C'}")


def write_trial_frame(dataset: Dataset, trial: Trial, frame: int, path: str | os.PathLike[str] | None = None) -> str:
    """Write :func:`trial_panel` of one frame as a PNG.

    Args:
        dataset: the open dataset (for the trial's calibration).
        trial: the trial.
        frame: frame index, negative from the end.
        path: PNG to write; default ``<trial>-<frame:04d>.png`` in the working directory.

    Returns:
        The path written.

    Raises:
        FrameIndexError: ``frame`` is outside ``-T..T-1``.
        ImageWriteError: the PNG could not be written.
    """
    index = frame_index(trial, frame)
    out = os.fspath(path) if path is not None else f"{trial.id}-{index:04d}.png"
    write_png(out, trial_panel(dataset, trial, index))
    return out
