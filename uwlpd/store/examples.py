"""Small generated trials for the demo, tests and storage benchmarks.

These are arrays with the right shapes, dtypes and some structure (a warm disk of "liquid"
on a depth plane), not a physical scene; :mod:`uwlpd.synth` makes realistic recordings.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uwlpd.meta.trial import RobotTrialMeta, SimTrialMeta, parse_trial_meta
from uwlpd.meta.vocab import ROBOT_VOCABULARY, SIM_VOCABULARY

FRAME_PERIOD_NS = 33_333_333
START_NS = 1_700_000_000_000_000_000


def robot_meta(trial_id: str, rng: np.random.Generator, **variables: Any) -> RobotTrialMeta:
    """A valid robot TrialMeta with random variables (``variables`` override them)."""
    chosen = {k: rng.choice(np.array(v, dtype=object)) for k, v in ROBOT_VOCABULARY.items()}
    chosen.update(variables)
    chosen = {k: (int(v) if k == "fill" else str(v)) for k, v in chosen.items()}
    if chosen["collection"] == "prior":
        chosen["target_ml"], chosen["initial_ml"] = 150.0, 300.0
    meta = parse_trial_meta({"trial_id": trial_id, "domain": "robot", "variables": chosen})
    assert isinstance(meta, RobotTrialMeta)
    return meta


def sim_meta(trial_id: str, rng: np.random.Generator, **variables: Any) -> SimTrialMeta:
    """A valid simulated-sequence TrialMeta with random variables."""
    chosen: dict[str, Any] = {k: rng.choice(np.array(v, dtype=object)) for k, v in SIM_VOCABULARY.items()}
    chosen = {k: (int(v) if k == "fill" else str(v)) for k, v in chosen.items()}
    chosen.update(
        scene=int(rng.integers(0, 50)), target_texture=int(rng.integers(1, 8)),
        source_texture=int(rng.integers(1, 8)), activity_video=int(rng.integers(1, 9)),
        reflectivity=float(rng.choice([0.0, 0.2, 0.5])), index_of_refraction=float(rng.choice([1.0, 1.33])),
        liquid_rendered=True,
    )
    chosen.update(variables)
    meta = parse_trial_meta({"trial_id": trial_id, "domain": "sim", "variables": chosen})
    assert isinstance(meta, SimTrialMeta)
    return meta


def robot_arrays(
    frames: int = 8, height: int = 48, width: int = 64, thermal_shape: tuple[int, int] | None = None,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Arrays of a robot trial: a textured image, a depth plane, a warm disk that grows.

    Returns:
        ``time_ns`` (T,) int64, ``color`` (T,H,W,3) uint8, ``depth`` (T,H,W) uint16 mm,
        ``thermal`` (T,h,w) uint16 cK, ``labels/liquid`` and ``labels/valid`` (T,H,W) uint8.
    """
    rng = np.random.default_rng(seed)
    th, tw = thermal_shape or (height * 16 // 15, width)
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.stack([xx * 255 // max(width - 1, 1), yy * 255 // max(height - 1, 1),
                     np.full_like(xx, 128)], axis=-1).astype(np.uint8)
    radius = np.linspace(0.0, min(height, width) / 4, frames)
    disk = ((yy - height / 2) ** 2 + (xx - width / 2) ** 2)[None] < (radius[:, None, None] ** 2)
    color = np.repeat(base[None], frames, axis=0)
    color = np.clip(color.astype(np.int16) + rng.integers(-8, 9, color.shape), 0, 255).astype(np.uint8)
    depth = (900 + yy // 2).astype(np.uint16)[None].repeat(frames, axis=0)
    depth[:, :2, :2] = 0
    tyy, txx = np.mgrid[0:th, 0:tw]
    tdisk = ((tyy - th / 2) ** 2 + (txx - tw / 2) ** 2)[None] < (radius[:, None, None] ** 2)
    thermal = np.where(tdisk, 32815, 29515).astype(np.uint16) + rng.integers(0, 30, (frames, th, tw)).astype(np.uint16)
    valid = np.ones((frames, height, width), np.uint8)
    valid[:, :, :2] = 0
    return {
        "time_ns": START_NS + FRAME_PERIOD_NS * np.arange(frames, dtype=np.int64),
        "color": color,
        "depth": depth,
        "thermal": thermal,
        "labels/liquid": (disk & (valid == 1)).astype(np.uint8),
        "labels/valid": valid,
    }


def sim_arrays(frames: int = 8, height: int = 48, width: int = 64, seed: int = 0) -> dict[str, np.ndarray]:
    """Arrays of a simulated sequence (no depth or thermal)."""
    robot = robot_arrays(frames, height, width, seed=seed)
    liquid = robot["labels/liquid"]
    liquid_all = liquid.copy()
    liquid_all[:, height // 2:, :] |= liquid[:, : height - height // 2, :]
    objects = np.where(liquid == 1, 3, 0).astype(np.uint8)
    objects[:, -height // 4:, :] = np.where(liquid[:, -height // 4:, :] == 1, 3, 2)
    return {"time_ns": robot["time_ns"], "color": robot["color"], "labels/liquid": liquid,
            "labels/liquid_all": liquid_all, "labels/objects": objects}
