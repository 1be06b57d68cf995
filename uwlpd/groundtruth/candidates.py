"""Steps 1-3 in one pass over the frames: register, normalize (with onset) and threshold.

Each frame is warped into one reused buffer, its range taken and, once the onset is known,
thresholded there; frames before the onset are warped again at the end with the onset frame's
range. The same as ``liquid_mask(register(...), onset_ranges(...))`` of the pure steps, without
holding the registered stack (276 MB for a full-size 15 s trial).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from uwlpd.calib.register import MapLike, register_into
from uwlpd.groundtruth import normalize as norm
from uwlpd.groundtruth.params import GroundTruthParams
from uwlpd.meta.radiometry import CENTIKELVIN, ThermalRadiometry
from uwlpd.recordings.sync import Frames


@dataclass
class Candidates:
    """Liquid candidates of a trial.

    Attributes:
        liquid: (T, H, W) bool, registered thermal above each frame's cut, valid pixels only.
        onset: the onset frame, ``None`` without one.
        cut: (T,) float64, the value a liquid pixel of each frame exceeds (``inf``: none can).
    """

    liquid: np.ndarray
    onset: int | None
    cut: np.ndarray


def liquid_candidates(thermal: Frames, thermal_map: MapLike, valid: np.ndarray, params: GroundTruthParams, *,
                      radiometry: ThermalRadiometry = CENTIKELVIN, onset_frame: int | None = None) -> Candidates:
    """Register, normalize and threshold every frame (steps 1-3 of docs/pipeline.md).

    Args:
        thermal: (T, h, w) thermal values. thermal_map: thermal -> color. valid: (H, W) bool.
        radiometry: how the values map to temperature: a linear profile finds the onset at
            ``params.onset_c``; a relative one by :func:`normalize.relative_onset`, once every
            frame's range is known.
        onset_frame: the onset given by the recording, overriding detection.
    """
    n, (h, w) = len(thermal), valid.shape
    dtype = np.uint16 if thermal.dtype == np.uint16 else np.float32
    buffer = np.empty((h, w), dtype)
    mask = valid.astype(np.uint8)
    liquid = np.zeros((n, h, w), bool)
    mins, maxs, cut = np.empty(n), np.empty(n), np.full(n, np.inf)
    onset = onset_frame
    # relative counts: every frame is thresholded at its own range, the onset is found at the end
    online = radiometry.has_temperature or onset is not None
    to_c = radiometry.cf_scale_offset() if radiometry.has_temperature else (1.0, 0.0)

    def threshold(t: int, lo: float, hi: float) -> None:
        cut[t] = norm.cut_values(np.array([lo]), np.array([hi]), params.threshold, np.dtype(dtype))[0]
        norm.above_cut(buffer[None], cut[t:t + 1], out=liquid[t:t + 1])
        liquid[t] &= valid

    waiting = []
    for t in range(n):
        register_into(thermal[t], thermal_map, buffer)
        mins[t], maxs[t], _, _ = cv2.minMaxLoc(buffer, mask)
        if onset is None and online and maxs[t] * to_c[0] + to_c[1] > params.onset_c:
            onset = t
        if params.use_onset and online and (onset is None or t < onset):
            waiting.append(t)
        else:
            threshold(t, mins[t], maxs[t])
    if not online and n:
        onset = norm.relative_onset(mins, maxs, params.onset_fraction, params.onset_rise)
        waiting = list(range(onset if onset is not None else n)) if params.use_onset else []
        liquid[waiting] = False
        cut[waiting] = np.inf
    if params.use_onset and onset is not None and onset < n:
        for t in waiting:  # before the onset: the onset frame's range
            register_into(thermal[t], thermal_map, buffer)
            threshold(t, mins[onset], maxs[onset])
    return Candidates(liquid, onset, cut)
