"""A small dataset for the site tests: robot trials with a calibration, and a simulated trial.

Made with the generated trials of :mod:`uwlpd.store.examples` (a warm disk of liquid that grows),
with one change: a white bar moves 3 px per frame across every color frame, so no two frames of a
trial look alike and a picture shows which frame it is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import uwlpd
from uwlpd.meta.calibration import CalibrationMeta
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.meta.trial import Quality
from uwlpd.store.examples import robot_arrays, robot_meta, sim_arrays, sim_meta

ROBOT = {  # trial id -> (source, fill, frames)
    "r-cup-30": ("cup", 30, 40),
    "r-mug-60": ("mug", 60, 37),
    "r-mug-90": ("mug", 90, 12),
}
SIM_ID = "scene3_render_v3_N_NW_low_far_5_6_02_133_True"
HEIGHT, WIDTH = 96, 128
CALIBRATION_ID = "cal-a"
TILE_WIDTH_PX = 64
"""Tile width the tests build with: color is reduced 2x."""


def moving_bar(color: np.ndarray) -> np.ndarray:
    """``color`` with a white bar at x = 3k (mod width) in frame k."""
    out = color.copy()
    for k in range(len(out)):
        x = (3 * k) % (out.shape[2] - 4)
        out[k, :, x:x + 4] = 255
    return out


def calibration_meta() -> tuple[CalibrationMeta, np.ndarray, np.ndarray]:
    """An affine calibration with two 9x6 views of corners, residuals ~0.2 px."""
    rng = np.random.default_rng(5)
    affine = np.array([[1.0, 0.0, 0.0], [0.0, 15 / 16, 0.0]])
    grid = np.stack(np.meshgrid(np.arange(9) * 8.0, np.arange(6) * 8.0), -1).reshape(-1, 2)
    thermal = np.concatenate([grid + np.array([20.0, 20.0]), grid + np.array([40.0, 30.0])]).astype(np.float32)
    color = (thermal @ affine[:, :2].T + affine[:, 2] + rng.normal(0, 0.2, thermal.shape)).astype(np.float32)
    meta = CalibrationMeta(
        calibration_id=CALIBRATION_ID, affine=affine.tolist(), rmse_px=0.2, frame_rmse_px={"v0": 0.18, "v1": 0.22},
        frames_used=["v0", "v1"], color_size=[WIDTH, HEIGHT], thermal_size=[WIDTH, HEIGHT * 16 // 15],
        source="board.mcap",
    )
    return meta, color, thermal


def robot_trial(trial_id: str, seed: int) -> tuple[Any, dict[str, np.ndarray]]:
    """A robot trial of :data:`ROBOT`, with its calibration and its onset in ``quality``."""
    source, fill, frames = ROBOT[trial_id]
    arrays = robot_arrays(frames, HEIGHT, WIDTH, seed=seed)
    arrays["color"] = moving_bar(arrays["color"])
    liquid = arrays["labels/liquid"].reshape(frames, -1).any(axis=1)
    onset = int(np.argmax(liquid)) if liquid.any() else None
    meta = robot_meta(trial_id, np.random.default_rng(seed), source=source, fill=fill, collection="new")
    meta = meta.model_copy(update={"calibration_id": CALIBRATION_ID,
                                   "quality": Quality(frames=frames, onset_frame=onset)})
    return meta, arrays


def make_site_dataset(path: Path) -> Path:
    """Write the dataset at ``path`` (Zarr or HDF5 by suffix) and return it."""
    info = DatasetInfo(name="site-test", version="2.1.0", description="trials for the browser tests",
                       citation="Schenck & Fox 2017")
    with uwlpd.create_dataset(path, info) as writer:
        writer.add_calibration(*calibration_meta())
        for seed, trial_id in enumerate(ROBOT):
            writer.add_trial(*robot_trial(trial_id, seed))
        arrays = sim_arrays(10, HEIGHT, WIDTH, seed=9)
        arrays["color"] = moving_bar(arrays["color"])
        writer.add_trial(sim_meta(SIM_ID, np.random.default_rng(9)), arrays)
    return path
