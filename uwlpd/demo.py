"""The demo job: build a small dataset from generated data, query it, describe it."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.dataset import create_dataset, open_dataset
from uwlpd.store.examples import robot_arrays, robot_meta, sim_arrays, sim_meta

DEMO_QUERY = 'source == "mug" and fill >= 60 and motion != "high"'


@dataclass
class DemoResult:
    """Where the demo put things and what its query found."""

    zarr_path: str
    hdf5_path: str
    query: str
    matches: list[str]


def run_demo(out_dir: str, *, robot_trials: int = 12, sim_trials: int = 4, frames: int = 16,
             seed: int = 0, progress: Callable[[int], None] | None = None) -> DemoResult:
    """Write a Zarr dataset of generated trials, convert it to HDF5, and query it.

    Args:
        out_dir: directory for the outputs (created; an earlier demo there is replaced).
        robot_trials, sim_trials, frames: size of the dataset.
        seed: random seed of the variables and arrays.
        progress: called with 1 after each trial is written.
    """
    from uwlpd.store.convert import convert_dataset

    os.makedirs(out_dir, exist_ok=True)
    zarr_path = os.path.join(out_dir, "demo.zarr")
    hdf5_path = os.path.join(out_dir, "demo.h5")
    rng = np.random.default_rng(seed)
    info = DatasetInfo(name="uwlpd-demo", description="generated arrays, not a physical scene")
    with create_dataset(zarr_path, info, overwrite=True) as writer:
        for i in range(robot_trials):
            fill = [60, 90, 30, 0][i % 4]
            meta = robot_meta(f"robot-{i:03d}", rng, source=["mug", "cup", "bottle"][i % 3], fill=fill)
            writer.add_trial(meta, robot_arrays(frames, 96, 128, seed=seed + i))
            progress(1) if progress else None
        for i in range(sim_trials):
            writer.add_trial(sim_meta(f"sim-{i:03d}", rng), sim_arrays(frames, 96, 128, seed=seed + i))
            progress(1) if progress else None
    if os.path.exists(hdf5_path):
        os.remove(hdf5_path)
    convert_dataset(zarr_path, hdf5_path)
    with open_dataset(hdf5_path) as ds:
        matches = ds.query(DEMO_QUERY)
    return DemoResult(zarr_path, hdf5_path, DEMO_QUERY, matches)
