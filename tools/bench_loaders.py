"""Benchmark: frames/s into a DataLoader with 2 workers, from the store vs from memory.

Inputs timed: rgb frames, gray+flow frames with flow computed on the fly, gray+flow frames with
flow read from ``cache/flow`` (``uwlpd precompute flow``, at 400x300) and 32-frame gray+flow
sequences. Each is run twice through the same transform code (resize 640x480 -> 400x300, gray,
Farneback or the cache, tensors): once reading the dataset (Zarr), once reading the same frames
(and the same cached flow) from in-memory numpy arrays, so the difference is the storage cost.

Run: ``.venv/bin/python tools/bench_loaders.py [--frames 96] [--trials 2] [--color-codec jpeg:90]``
(``--color-codec``: how the dataset stores color; the in-memory side holds the frames it decodes to).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

import uwlpd
from uwlpd.loaders import FULL_SIZE, FrameDataset, LoaderParams, SequenceDataset
from uwlpd.loaders.fields import read_fields
from uwlpd.loaders.flowcache import FLOW_CACHE, compute_flow, flow_cache_attrs, precompute_flow
from uwlpd.store.examples import robot_arrays, robot_meta
from uwlpd.store.writer import DatasetWriter


class ArrayTrial:
    """Just enough of :class:`uwlpd.Trial` for :func:`~uwlpd.loaders.fields.read_fields`, backed by numpy arrays."""

    def __init__(self, trial_id: str, arrays: dict[str, np.ndarray]) -> None:
        self.id, self.arrays = trial_id, arrays
        self.color = arrays["color"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def __len__(self) -> int:
        return len(self.color)


class AttrArray(np.ndarray):
    """A numpy array with zarr-like ``attrs`` (for the in-memory ``cache/flow``)."""

    attrs: dict[str, Any]


def memory_flow(color: np.ndarray) -> AttrArray:
    """The ``cache/flow`` that ``uwlpd precompute flow`` writes, in memory."""
    flow = compute_flow(color, 0, len(color), FULL_SIZE).view(AttrArray)
    flow.attrs = flow_cache_attrs(FULL_SIZE)
    return flow


class MemoryDataset(Dataset[dict[str, Any]]):
    """Same index and transforms as a loader dataset, frames from memory."""

    def __init__(self, trials: dict[str, ArrayTrial], index: list[tuple[str, int]], length: int,
                 params: LoaderParams) -> None:
        self.trials, self.index, self.length, self.params = trials, index, length, params

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, item: int) -> dict[str, Any]:
        trial_id, start = self.index[item]
        p = self.params
        window = read_fields(self.trials[trial_id], start, start + self.length, p.fields, flow_size=p.size,
                             flow_cache=p.flow_cache)
        if self.length == 1:
            window = {k: v[0] for k, v in window.items()}
        sample: dict[str, Any] = p.transform()(window, np.random.default_rng(item))
        return sample


def worker_init(_: int) -> None:
    torch.set_num_threads(1)


def frames_per_s(
    dataset: Dataset[dict[str, Any]], frames_per_item: int, batch: int, repeats: int = 2,
) -> float:
    """Best of ``repeats`` passes (the machine is shared; the best is the least disturbed)."""
    best = 0.0
    for _ in range(repeats):
        loader = DataLoader(dataset, batch_size=batch, num_workers=2, shuffle=True,
                            worker_init_fn=worker_init, generator=torch.Generator().manual_seed(0))
        start = time.perf_counter()
        count = sum(b["label"].shape[0] for b in loader) * frames_per_item
        best = max(best, count / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=96, help="frames per trial (640x480)")
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--color-codec", default=None, help="color codec of the dataset (default lossless)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.zarr"
        memory: dict[str, ArrayTrial] = {}
        with DatasetWriter.create(path, {"name": "bench"}, color_codec=args.color_codec) as writer:
            written = {}
            for i in range(args.trials):
                written[i] = arrays = robot_arrays(args.frames, 480, 640, seed=i)
                writer.add_trial(robot_meta(f"t{i}", rng), arrays)
        with uwlpd.open_dataset(path) as ds:
            for i, arrays in written.items():
                stored = {**arrays, "color": ds.trial(f"t{i}").color[:]} if args.color_codec else arrays
                memory[f"t{i}"] = ArrayTrial(f"t{i}", {**stored, FLOW_CACHE: memory_flow(stored["color"])})
        precompute_flow(path, size=FULL_SIZE)
        print(f"{args.trials} trials x {args.frames} frames 640x480 -> 400x300; DataLoader, 2 workers; color "
              f"{args.color_codec or 'lossless'}")
        print(f"{'input':<34}{'store frames/s':>16}{'memory frames/s':>17}{'store/memory':>14}")
        cases = [("rgb frames", "rgb", None, 16, "ignore"),
                 ("gray+flow frames (on the fly)", "gray+flow", None, 16, "ignore"),
                 ("gray+flow frames (cached)", "gray+flow", None, 16, "require"),
                 ("gray+flow 32-frame sequences", "gray+flow", 32, 1, "ignore"),
                 ("gray+flow 32-frame seqs (cached)", "gray+flow", 32, 1, "require")]
        for label, inputs, window, batch, flow_cache in cases:
            params = LoaderParams(inputs=inputs, flow_cache=flow_cache)
            stored: FrameDataset | SequenceDataset
            if window is None:
                stored = FrameDataset(path, params=params)
            else:
                stored = SequenceDataset(path, window=window, stride=window // 2, params=params)
            length = window or 1
            in_memory = MemoryDataset(memory, stored.index, length, params)
            memory_fps = frames_per_s(in_memory, length, batch)
            store_fps = frames_per_s(stored, length, batch)
            print(f"{label:<34}{store_fps:>16,.0f}{memory_fps:>17,.0f}{store_fps / memory_fps:>14.2f}")


if __name__ == "__main__":
    main()
