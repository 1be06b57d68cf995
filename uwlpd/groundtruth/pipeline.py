"""The ground-truth pipeline: registered thermal + depth -> liquid mask per frame."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from uwlpd.calib.register import register, valid_mask
from uwlpd.errors import GroundTruthError
from uwlpd.groundtruth import normalize as norm
from uwlpd.groundtruth.depth_filter import depth_filter
from uwlpd.groundtruth.params import GroundTruthParams
from uwlpd.groundtruth.table import (
    PlaneFit,
    find_target,
    fit_table_plane,
    height_above_plane,
    on_table,
    keep_region,
)
from uwlpd.meta.trial import CameraModel


@dataclass
class GroundTruthInputs:
    """What the pipeline needs of one synchronised trial.

    Attributes:
        depth_mm: (T, H, W) uint16, registered to color.
        thermal_c: (T, h, w) float32 thermal frames, deg C, in the thermal camera's pixels.
        affine: 2x3 thermal -> color. camera: color intrinsics.
        moving_target: find the target per frame (high motion) instead of once.
        onset_frame: onset given by the recording, overriding detection.
        near_m: depth filter distance the trial asks for.
    """

    depth_mm: np.ndarray
    thermal_c: np.ndarray
    affine: np.ndarray
    camera: CameraModel
    moving_target: bool = False
    onset_frame: int | None = None
    near_m: float | None = None


@dataclass
class GroundTruthResult:
    """The labels and what was found on the way.

    Attributes:
        liquid: (T, H, W) uint8 0/1. valid: (H, W) uint8 0/1.
        onset: first liquid frame or ``None``. plane: the table fit (``None`` if skipped).
        steps: per-step masks (T, H, W) bool when asked for: ``threshold``, ``table``, ``depth``.
        timings_s: seconds per step.
    """

    liquid: np.ndarray
    valid: np.ndarray
    onset: int | None
    plane: PlaneFit | None
    steps: dict[str, np.ndarray] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)


def ground_truth(inputs: GroundTruthInputs, params: GroundTruthParams | None = None, *,
                 keep_steps: bool = False, where: str = "trial") -> GroundTruthResult:
    """Run the five steps of DESIGN.md ("Ground truth") on one trial."""
    params = params or GroundTruthParams()
    timings: dict[str, float] = {}
    clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = timings.get(name, 0.0) + now - clock
        clock = now

    depth = inputs.depth_mm
    size = (depth.shape[2], depth.shape[1])
    thermal_size = (inputs.thermal_c.shape[2], inputs.thermal_c.shape[1])
    valid = valid_mask(inputs.affine, thermal_size, size)
    if not valid.any():
        raise GroundTruthError(f"{where}: the calibration maps no thermal pixel into the color image")
    temps = register(inputs.thermal_c, inputs.affine, size)
    lap("register")
    mins, maxs = norm.frame_ranges(temps, valid)
    onset = inputs.onset_frame if inputs.onset_frame is not None else norm.detect_onset(maxs, params.onset_c)
    liquid = norm.threshold(norm.normalize(temps, mins, maxs, onset if params.use_onset else 0), params.threshold)
    liquid &= valid[None]
    lap("normalize+threshold")
    steps = {"threshold": liquid.copy()} if keep_steps else {}
    plane = None
    if params.use_table and liquid.any():
        plane = _table_step(liquid, inputs, params, where)
        steps.update({"table": liquid.copy()} if keep_steps else {})
    lap("table")
    if params.use_depth_filter:
        liquid = depth_filter(liquid, depth, inputs.near_m if inputs.near_m is not None else params.near_m)
        steps.update({"depth": liquid.copy()} if keep_steps else {})
    lap("depth_filter")
    return GroundTruthResult(liquid.astype(np.uint8), valid.astype(np.uint8), onset, plane, steps, timings)


def _table_step(liquid: np.ndarray, inputs: GroundTruthInputs, params: GroundTruthParams, where: str) -> PlaneFit:
    """Drop liquid on the table plane, in place, except above the target's lip."""
    depth = inputs.depth_mm
    picks = np.linspace(0, len(depth) - 1, min(params.plane_frames, len(depth))).round().astype(int)
    reference = _median_depth(depth[picks])
    plane = fit_table_plane(reference, inputs.camera, params, where)
    box = None if inputs.moving_target else find_target(reference, inputs.camera, plane.plane, params)
    for t in np.flatnonzero(liquid.reshape(len(liquid), -1).any(axis=1)):
        if inputs.moving_target:
            box = find_target(depth[t], inputs.camera, plane.plane, params)
        table = on_table(height_above_plane(depth[t], inputs.camera, plane.plane), params.table_tolerance_m)
        keep = keep_region(box, table.shape, params.lip_margin_px)
        liquid[t] &= ~(table & ~keep)
    return plane


def _median_depth(frames: np.ndarray) -> np.ndarray:
    """Per-pixel median of the readings (ignoring 0 = no reading), uint16."""
    data = np.where(frames > 0, frames.astype(np.float32), np.nan)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(data, axis=0)
    return np.nan_to_num(med, nan=0.0).astype(np.uint16)
