"""Pictures of a trial frame: color with the liquid mask, depth, registered thermal, side by side."""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.calib.register import BoxRegistration, register
from uwlpd.errors import UwlpdError
from uwlpd.store.dataset import Dataset, Trial

LIQUID_RGB = np.array([0, 200, 255], np.float32)


def overlay_mask(color: np.ndarray, mask: np.ndarray, alpha: float = 0.55) -> np.ndarray:
    """(H, W, 3) uint8: ``color`` tinted where ``mask`` is set, with the mask's outline."""
    out = color.astype(np.float32)
    m = mask.astype(bool)
    out[m] = (1 - alpha) * out[m] + alpha * LIQUID_RGB
    edges = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).astype(bool)
    out[edges] = LIQUID_RGB
    return out.astype(np.uint8)


def colorize(values: np.ndarray, valid: np.ndarray, lo: float, hi: float, cmap: int) -> np.ndarray:
    """(H, W, 3) uint8 RGB false colour of ``values`` scaled from [lo, hi]; invalid pixels black."""
    scaled = np.clip((values.astype(np.float32) - lo) / max(hi - lo, 1e-6), 0, 1)
    rgb = cv2.cvtColor(cv2.applyColorMap((scaled * 255).astype(np.uint8), cmap), cv2.COLOR_BGR2RGB)
    rgb[~valid.astype(bool)] = 0
    return np.asarray(rgb, np.uint8)


def _label(image: np.ndarray, text: str) -> np.ndarray:
    out = image.copy()
    cv2.putText(out, text, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
    return out


def trial_panel(dataset: Dataset, trial: Trial, frame: int) -> np.ndarray:
    """(H, 3W, 3) uint8 RGB: color + liquid mask | depth | thermal registered to color."""
    n = len(trial)
    if not -n <= frame < n:
        raise UwlpdError(f"trial {trial.id!r} has {n} frames; frame {frame} does not exist")
    color = trial.color[frame]
    panels = [_label(overlay_mask(color, trial.labels.liquid[frame]), f"{trial.id}  frame {frame % n}")]
    if "depth" in trial.arrays:
        depth = trial.depth[frame]
        seen = depth > 0
        lo, hi = (np.percentile(depth[seen], [2, 98]) if seen.any() else (0, 1))
        panels.append(_label(colorize(depth, seen, float(lo), float(hi), cv2.COLORMAP_VIRIDIS), "depth"))
    if "thermal" in trial.arrays and trial.meta.calibration_id in dataset.calibration_ids:
        thermal_map = dataset.calibrations[trial.meta.calibration_id].map
        relative = not trial.thermal_radiometry.has_temperature  # counts only: shown as counts
        thermal = np.asarray(trial.thermal[frame], np.float32) if relative else np.asarray(trial.thermal_c(frame))
        if thermal_map.parallax is not None and "depth" in trial.arrays:  # each pixel at its own depth
            whole = (0, 0, color.shape[1], color.shape[0])
            temps = BoxRegistration(thermal, trial.depth[frame], thermal_map, whole).values
        else:
            temps = register(thermal, thermal_map, (color.shape[1], color.shape[0]))
        valid = trial.labels["valid"][frame] if "valid" in trial.labels else np.ones(temps.shape, bool)
        lo, hi = np.percentile(temps[valid.astype(bool)], [1, 99.9]) if valid.any() else (0.0, 1.0)
        panels.append(_label(colorize(temps, valid, float(lo), float(hi), cv2.COLORMAP_INFERNO),
                             f"thermal {lo:.0f}-{hi:.0f} {'counts' if relative else 'C'}"))
    return np.concatenate(panels, axis=1)


def write_png(path: str, rgb: np.ndarray) -> None:
    """Write an RGB image as PNG."""
    if not cv2.imwrite(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise UwlpdError(f"{path}: could not write the image")
