"""The ground-truth pipeline: registered thermal + depth -> liquid mask per frame."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from uwlpd.calib.register import valid_mask
from uwlpd.errors import GroundTruthError
from uwlpd.groundtruth.candidates import liquid_candidates
from uwlpd.groundtruth.depth_filter import depth_filter
from uwlpd.groundtruth.parallax import register_at_depth
from uwlpd.groundtruth.params import GroundTruthParams
from uwlpd.groundtruth.table import PlaneFit, drop_table, find_target, fit_table_plane, median_depth
from uwlpd.meta.geometry import ThermalMap
from uwlpd.meta.radiometry import CENTIKELVIN, ThermalRadiometry
from uwlpd.meta.trial import CameraModel
from uwlpd.recordings.sync import Frames


@dataclass
class GroundTruthInputs:
    """What the pipeline needs of one synchronised trial.

    Attributes:
        depth_mm: (T, H, W) uint16, registered to color.
        thermal: (T, h, w) uint16 thermal counts in the thermal camera's pixels.
        thermal_map: the calibration's thermal -> color map; with its parallax, pixels are also
            registered at their own depth. camera: color intrinsics.
        radiometry: how the counts map to temperature; with ``relative`` the onset is found by
            relative criteria (docs/pipeline.md).
        moving_target: find the target per frame (high motion) instead of once.
        onset_frame: onset given by the recording, overriding detection.
        near_m: depth filter distance the trial asks for.
    """

    depth_mm: Frames
    thermal: Frames
    thermal_map: ThermalMap
    camera: CameraModel
    radiometry: ThermalRadiometry = CENTIKELVIN
    moving_target: bool = False
    onset_frame: int | None = None
    near_m: float | None = None


@dataclass
class GroundTruthResult:
    """The labels and what was found on the way.

    Attributes:
        liquid: (T, H, W) uint8 0/1. valid: (H, W) uint8 0/1.
        onset: first liquid frame or ``None``. plane: the table fit (``None`` if skipped).
        steps: per-step masks (T, H, W) bool when asked for: ``threshold``, ``parallax`` (where the
            calibration has it), ``table``, ``depth``.
        timings_s: seconds per step.
    """

    liquid: np.ndarray
    valid: np.ndarray
    onset: int | None
    plane: PlaneFit | None
    steps: dict[str, np.ndarray] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)


class _Laps:
    def __init__(self) -> None:
        self.times: dict[str, float] = {}
        self._last = time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + now - self._last
        self._last = now


def ground_truth(inputs: GroundTruthInputs, params: GroundTruthParams | None = None, *,
                 keep_steps: bool = False, where: str = "trial") -> GroundTruthResult:
    """Run the five steps of DESIGN.md ("Ground truth") on one trial."""
    params = params or GroundTruthParams()
    lap = _Laps()
    depth = inputs.depth_mm
    size = (depth.shape[2], depth.shape[1])
    valid = valid_mask(inputs.thermal_map, (inputs.thermal.shape[2], inputs.thermal.shape[1]), size)
    if not valid.any():
        raise GroundTruthError(f"{where}: the calibration maps no thermal pixel into the color image")
    found = liquid_candidates(inputs.thermal, inputs.thermal_map, valid, params,
                              radiometry=inputs.radiometry, onset_frame=inputs.onset_frame)
    liquid, onset = found.liquid, found.onset
    lap("register+normalize+threshold")
    steps: dict[str, np.ndarray] = {}
    def keep(name: str) -> None:
        if keep_steps:
            steps[name] = liquid.copy()

    keep("threshold")
    if params.use_parallax and inputs.thermal_map.parallax is not None:
        register_at_depth(liquid, valid, found.cut, inputs.thermal, inputs.depth_mm, inputs.thermal_map)
        keep("parallax")
        lap("parallax")
    plane = None
    if params.use_table and liquid.any():
        plane = _table_step(liquid, inputs, params, where)
        keep("table")
    lap("table")
    if params.use_depth_filter:
        liquid = depth_filter(liquid, depth, inputs.near_m if inputs.near_m is not None else params.near_m)
        keep("depth")
    lap("depth_filter")
    return GroundTruthResult(liquid.view(np.uint8), valid.astype(np.uint8), onset, plane, steps, lap.times)


def _table_step(liquid: np.ndarray, inputs: GroundTruthInputs, params: GroundTruthParams, where: str) -> PlaneFit:
    """Drop liquid on the table plane, in place, except inside and above the target."""
    depth = inputs.depth_mm
    picks = np.linspace(0, len(depth) - 1, min(params.plane_frames, len(depth))).round().astype(int)
    reference = median_depth(depth[picks])
    plane = fit_table_plane(reference, inputs.camera, params, where)
    target = find_target(reference, inputs.camera, plane.plane, params)
    for t in np.flatnonzero(liquid.reshape(len(liquid), -1).any(axis=1)):
        if inputs.moving_target and params.track_target and t % params.target_every_frames == 0:
            target = find_target(depth[t], inputs.camera, plane.plane, params) or target
        drop_table(liquid[t], depth[t], inputs.camera, plane.plane, target, params)
    return plane
