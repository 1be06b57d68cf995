"""Step 3b: the candidates thresholded again with each pixel registered at its own depth.

Where the calibration measured the parallax of the cameras' baseline (docs/pipeline.md).
"""

from __future__ import annotations

import cv2
import numpy as np

from uwlpd.calib.register import BoxRegistration, parallax_reach_px
from uwlpd.groundtruth import normalize as norm
from uwlpd.meta.geometry import ThermalMap
from uwlpd.recordings.sync import Frames


def register_at_depth(liquid: np.ndarray, valid: np.ndarray, cut: np.ndarray, thermal: Frames, depth_mm: Frames,
                      thermal_map: ThermalMap) -> None:
    """Threshold again, in place, around each frame's candidates with the thermal frame registered
    at every pixel's own depth: the same cut, the parallax undone. Points the thermal camera
    cannot see are not liquid; points it sees past the falling stream keep their affine label.

    Args:
        liquid: (T, H, W) bool candidates from the affine registration, changed in place.
        valid: (H, W) bool. cut: (T,) each frame's cut. thermal: (T, h, w). depth_mm: (T, H, W).
        thermal_map: the calibration, with its parallax.
    """
    h, w = liquid.shape[1:]
    for t in np.flatnonzero(liquid.reshape(len(liquid), -1).any(axis=1)):
        depth = np.asarray(depth_mm[t])
        x, y, bw, bh = cv2.boundingRect(liquid[t].view(np.uint8))
        pad = parallax_reach_px(depth, thermal_map) + 1
        x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + bw + pad, w), min(y + bh + pad, h)
        found = BoxRegistration(np.asarray(thermal[t]), depth, thermal_map, (x0, y0, x1, y1))
        before = liquid[t, y0:y1, x0:x1]
        after = norm.above_cut(found.values[None], cut[t:t + 1])[0] & valid[y0:y1, x0:x1]
        hidden = found.hidden(after)
        after &= ~hidden
        uncertain = found.behind_unread((before ^ after) & ~hidden)
        liquid[t, y0:y1, x0:x1] = np.where(uncertain, before, after)
