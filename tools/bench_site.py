"""Benchmark: the dataset browser (``uwlpd browse``) at the default size.

1. One 450-frame synthetic robot trial (640x480, through the full pipeline) built alone: build
   time, against reading the arrays it draws from in the same process (the floor), and the size
   of its assets (the target is <= 3 MB).
2. A multi-trial dataset (copies of slices of that trial, so every trial has real content): a
   fresh build with 1 and 2 worker processes, a rebuild with nothing changed, and a rebuild after
   one trial was re-written.

    .venv/bin/python tools/bench_site.py [--dataset DS] [--trials 6] [--frames-each 150] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

import uwlpd
from uwlpd.calib.calibrate import calibrate_path, save_calibration
from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.meta.dataset import DatasetInfo
from uwlpd.store.dataset import Dataset, open_dataset
from uwlpd.synth.calibration import BoardRecordingParams, write_calibration_recording
from uwlpd.synth.robot import random_trial_params, write_robot_trial
from uwlpd.viz.site import SiteParams, build_site

ARRAYS = ("time_ns", "color", "depth", "thermal", "labels/liquid", "labels/valid")


def make_trial_dataset(root: Path, frames: int) -> Path:
    """One synthetic robot trial of ``frames`` frames at 640x480 through calibrate + ingest."""
    params = random_trial_params(0, 11, frames=frames)
    params = params.model_copy(update={"variables": params.variables.model_copy(
        update={"fill": 90, "trajectory": "dump", "motion": "moderate"})})
    recording = write_robot_trial(root / "raw", params)
    board = write_calibration_recording(root / "cal", BoardRecordingParams())
    calib = root / "calib.json"
    save_calibration(calibrate_path(str(board)), str(calib))
    dataset = root / "one.zarr"
    ingest([str(recording)], str(calib), str(dataset), IngestOptions(workers=1, info=DatasetInfo(name="bench")))
    return dataset


def read_floor_s(ds: Dataset, trial_id: str) -> float:
    """Seconds to read every frame of the arrays a trial page is drawn from, one frame at a time."""
    trial = ds.trials[trial_id]
    start = time.perf_counter()
    for name in ARRAYS[1:]:
        if name in trial.arrays:
            array = trial.arrays[name]
            for i in range(len(array)):
                np.asarray(array[i])
    return time.perf_counter() - start


def make_multi(source: Path, out: Path, trials: int, frames_each: int) -> list[str]:
    """``trials`` trials cut from the source trial at different offsets (ids ``bench-NN``)."""
    with open_dataset(source) as ds, uwlpd.create_dataset(out, ds.info) as writer:
        for cid in ds.calibration_ids:
            cal = ds.calibrations[cid]
            writer.add_calibration(cal.meta, cal.points_color, cal.points_thermal)
        trial = ds.trials[ds.trial_ids[0]]
        n = len(trial)
        ids = []
        for k in range(trials):
            start = (k * (n - frames_each)) // max(trials - 1, 1)
            meta = trial.meta.model_copy(update={"trial_id": f"bench-{k:02d}", "quality": None})
            arrays = {a: np.asarray(trial.arrays[a][start:start + frames_each]) for a in ARRAYS if a in trial.arrays}
            writer.add_trial(meta, arrays, array_attrs={"thermal": trial.thermal.attrs})
            ids.append(meta.trial_id)
    return ids


def timed(fn: object, *args: object, **kwargs: object) -> tuple[float, object]:
    """Wall time of one call and its result; prints the machine's load average before and after."""
    before = os.getloadavg()[0]
    cpu = _cpu_s()
    start = time.perf_counter()
    result = fn(*args, **kwargs)  # type: ignore[operator]
    took = time.perf_counter() - start
    print(f"    ({took:.1f} s wall, {_cpu_s() - cpu:.1f} CPU-s in this process and its workers, "
          f"load average {before:.1f} -> {os.getloadavg()[0]:.1f})")
    return took, result


def _cpu_s() -> float:
    """CPU seconds of this process and its finished child processes (the build's workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default=None, help="A dataset whose first trial is the 450-frame trial.")
    parser.add_argument("--frames", type=int, default=450)
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--frames-each", type=int, default=150)
    parser.add_argument("--keep", default=None, help="Keep the datasets and sites here.")
    args = parser.parse_args()
    root = Path(args.keep or tempfile.mkdtemp(prefix="bench-site-"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        source = Path(args.dataset) if args.dataset else make_trial_dataset(root, args.frames)
        params = SiteParams()
        with open_dataset(source) as ds:
            tid = ds.trial_ids[0]
            frames = len(ds.trials[tid])
            size = ds.trials[tid].color.shape[1:3]
            floor = read_floor_s(ds, tid)
        build_s, report = timed(build_site, source, root / "site-one", query=f'trial_id == "{tid}"', params=params)
        assets = report.asset_bytes[tid]  # type: ignore[attr-defined]
        print(f"one trial: {frames} frames {size[1]}x{size[0]}, tile {params.tile_width_px} px {params.image_format} "
              f"q{params.quality}")
        print(f"  build {build_s:.1f} s ({1000 * build_s / frames:.1f} ms/frame), reading its arrays {floor:.1f} s: "
              f"{build_s / floor:.1f}x the read floor")
        print(f"  assets {assets / 1e6:.2f} MB ({assets / frames / 1e3:.1f} kB/frame); whole site "
              f"{report.total_bytes / 1e6:.2f} MB")  # type: ignore[attr-defined]
        multi = root / "multi.zarr"
        ids = make_multi(source, multi, args.trials, args.frames_each)
        t1, _ = timed(build_site, multi, root / "site-w1", workers=1, params=params)
        t2, _ = timed(build_site, multi, root / "site-w2", workers=2, params=params)
        t_same, same = timed(build_site, multi, root / "site-w2", workers=2, params=params)
        with open_dataset(multi) as ds:
            trial = ds.trials[ids[0]]
            arrays = {a: np.asarray(trial.arrays[a][...]) for a in ARRAYS if a in trial.arrays}
            meta, attrs = trial.meta, {"thermal": trial.thermal.attrs}
        arrays["labels/liquid"][:] = 0  # other labels: the trial must be drawn again
        with uwlpd.DatasetWriter.open(multi) as writer:
            writer.add_trial(meta, arrays, array_attrs=attrs, overwrite=True)
        t_one, one = timed(build_site, multi, root / "site-w2", workers=2, params=params)
        per = args.trials
        print(f"{per} trials x {args.frames_each} frames: 1 worker {t1:.1f} s ({t1 / per:.1f} s/trial), "
              f"2 workers {t2:.1f} s ({t2 / per:.1f} s/trial, {t1 / t2:.2f}x faster)")
        print(f"  rebuild, nothing changed: {t_same:.2f} s ({len(same.reused)} reused, "  # type: ignore[attr-defined]
              f"{t_same / t1:.3f}x a fresh build)")
        print(f"  rebuild, one trial re-written: {t_one:.1f} s ({len(one.built)} built, "  # type: ignore[attr-defined]
              f"{len(one.reused)} reused)")  # type: ignore[attr-defined]
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
