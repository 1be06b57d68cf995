"""Benchmark: one 450-frame synthetic MCAP trial through the full pipeline into Zarr.

Compared with the floor measured in the same run: reading the same MCAP and writing the same
arrays with the same codecs, no ground truth. Then the aggregate rate of ``uwlpd ingest`` with
2 worker processes on two such trials.

    .venv/bin/python tools/bench_ingest.py [--frames 450] [--keep DIR] [--color-codec jpeg:90]

``--color-codec`` stores color with that codec in the floor, the pipeline and the 2-worker run
alike, so the floor is the cost of reading the MCAP and encoding the arrays with that codec.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from uwlpd.calib.calibrate import calibrate_path, save_calibration
from uwlpd.ingest.batch import IngestOptions, ingest
from uwlpd.ingest.trial import convert_recording
from uwlpd.meta.color_codec import parse_color_codec
from uwlpd.recordings import open_recording
from uwlpd.store.examples import robot_meta
from uwlpd.store.writer import DatasetWriter
from uwlpd.synth.calibration import BoardRecordingParams, write_calibration_recording
from uwlpd.synth.robot import random_trial_params, write_robot_trial

FPS = 30.0


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and its finished children (the worker processes)."""
    import resource

    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def make_inputs(root: Path, frames: int) -> tuple[list[Path], Path]:
    trials = []
    for i in range(2):
        params = random_trial_params(i, 11, frames=frames)
        params = params.model_copy(update={"variables": params.variables.model_copy(
            update={"fill": 90, "trajectory": "dump", "motion": "moderate"})})
        trials.append(write_robot_trial(root / "raw", params))
    board = write_calibration_recording(root / "cal", BoardRecordingParams())
    calib = root / "calib.json"
    save_calibration(calibrate_path(str(board)), str(calib))
    return trials, calib


def floor_once(recording: Path, out: Path, codec: str | None = None) -> float:
    start = time.perf_counter()
    rec = open_recording(recording)
    n = min(len(rec.color), len(rec.depth), len(rec.thermal))
    arrays = {
        "time_ns": rec.color.stamps_ns[:n], "color": rec.color.frames[:n], "depth": rec.depth.frames[:n],
        "thermal": rec.thermal.frames[:n], "labels/liquid": np.zeros(rec.depth.frames[:n].shape, np.uint8),
        "labels/valid": np.ones(rec.depth.frames[:n].shape, np.uint8),
    }
    with DatasetWriter.create(out, {"name": "floor"}, color_codec=codec) as writer:
        writer.add_trial(robot_meta("floor", np.random.default_rng(0)), arrays)
    return time.perf_counter() - start


def mcap_read_once(recording: Path) -> tuple[float, float]:
    """Seconds to walk every message of the MCAP: as uwlpd reads it (front to back, chunk CRCs
    checked), and with mcap's seeking reader and no CRCs (how uwlpd read it before)."""
    from mcap.reader import make_reader

    from uwlpd.recordings.mcap import iter_messages

    start = time.perf_counter()
    with open(recording, "rb") as fh:
        checked = sum(len(m.data) for _s, _c, m in iter_messages(fh, str(recording)))
    middle = time.perf_counter()
    with open(recording, "rb") as fh:
        unchecked = sum(len(m.data) for _s, _c, m in make_reader(fh).iter_messages(log_time_order=False))
    assert checked == unchecked
    return middle - start, time.perf_counter() - middle


def pipeline_once(recording: Path, calib: Path, out: Path, codec: str | None = None) -> tuple[float, dict[str, float]]:
    from uwlpd.calib.calibrate import load_calibration

    meta = load_calibration(str(calib)).meta
    start = time.perf_counter()
    converted = convert_recording(str(recording), meta)
    write = time.perf_counter()
    with DatasetWriter.create(out, {"name": "pipeline"}, color_codec=codec) as writer:
        writer.add_trial(converted.meta, converted.arrays)
    done = time.perf_counter()
    return done - start, {**converted.timings_s, "write": done - write}


def accuracy(dataset: Path, trials: list[Path]) -> None:
    """Mean IoU over frames with liquid of each ingested trial against the generator's truth."""
    from uwlpd.store.dataset import open_dataset
    from uwlpd.synth.truth import load_truth

    print("\nground truth against the generator's truth (full size):")
    with open_dataset(dataset) as ds:
        for raw in trials:
            trial = ds.trials[raw.name]
            truth = load_truth(raw / "truth.npz")
            assert truth.liquid is not None
            true = truth.liquid[np.searchsorted(truth.color_stamp_ns, trial.time_ns[:])].astype(bool)
            pred = trial.labels.liquid[:].astype(bool)
            frames = np.flatnonzero(true.reshape(len(true), -1).any(axis=1))
            ious = [(pred[t] & true[t]).sum() / (pred[t] | true[t]).sum() for t in frames]
            v = trial.meta.variables
            print(f"  {raw.name}  {v.source} -> {v.target}, {v.motion} motion: mean IoU {np.mean(ious):.3f} "
                  f"over {len(frames)} frames with liquid (target >= 0.90)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=450)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--keep", type=Path, default=None, help="Reuse/keep generated inputs here.")
    parser.add_argument("--color-codec", default=None, help="Color codec of every dataset written (default lossless).")
    args = parser.parse_args()
    codec = None if args.color_codec is None else parse_color_codec(args.color_codec)
    try:
        with open("/proc/pressure/cpu") as fh:
            print(f"cpu pressure before: {fh.readline().strip()}")
    except OSError:
        pass
    root = args.keep or Path(tempfile.mkdtemp(prefix="bench-ingest-"))
    trials = sorted((root / "raw").glob("*")) if (root / "calib.json").exists() else []
    calib = root / "calib.json"
    if len(trials) < 2:
        t0 = time.perf_counter()
        trials, calib = make_inputs(root, args.frames)
        print(f"generated 2 trials of {args.frames} frames + calibration in {time.perf_counter() - t0:.1f} s")
    recording = next(trials[0].glob("*.mcap"))
    work = Path(tempfile.mkdtemp(prefix="bench-ingest-out-"))
    try:
        floors, pipes, stages, reads = [], [], [], []
        floor_cpu, pipe_cpu = [], []
        for k in range(args.repeat):  # interleaved so drift on a shared machine hits both alike
            reads.append(mcap_read_once(recording))
            before = cpu_seconds()
            floors.append(floor_once(recording, work / f"floor{k}.zarr", args.color_codec))
            middle = cpu_seconds()
            seconds, timing = pipeline_once(recording, calib, work / f"pipe{k}.zarr", args.color_codec)
            floor_cpu.append(middle - before)
            pipe_cpu.append(cpu_seconds() - middle)
            pipes.append(seconds)
            stages.append(timing)
        floor, pipe = min(floors), min(pipes)
        duration = args.frames / FPS
        print(f"\ntrial: {args.frames} frames ({duration:.0f} s at 30 Hz), color 640x480, thermal 640x512, "
              f"color codec {codec or 'lossless'}")
        runs = {name: ", ".join(f"{x:.2f}" for x in values) for name, values in (("floor", floors), ("pipe", pipes))}
        print(f"floor (read MCAP, CRCs checked, + write arrays): {floor:6.2f} s   runs: {runs['floor']}")
        print(f"full pipeline:                                   {pipe:6.2f} s   runs: {runs['pipe']}")
        print(f"ratio pipeline / floor:                          {pipe / floor:6.2f}x   (target <= 1.5x)")
        print(f"CPU seconds, best floor / best pipeline:         {min(floor_cpu):6.2f} / {min(pipe_cpu):.2f} = "
              f"{min(pipe_cpu) / min(floor_cpu):.2f}x (less disturbed by other load than wall time)")
        checked, unchecked = min(r[0] for r in reads), min(r[1] for r in reads)
        print(f"MCAP messages, CRCs checked:                     {checked:6.2f} s   without CRCs (seeking reader): "
              f"{unchecked:.2f} s (+{checked - unchecked:.2f} s; the floor and the pipeline both check them)")
        best = stages[int(np.argmin(pipes))]
        print("\nstage times of the best pipeline run (s):")
        for name, value in best.items():
            print(f"  {name:34s} {value:6.2f}")
        start, cpu_start = time.perf_counter(), cpu_seconds()
        ingest([str(t) for t in trials], str(calib), str(work / "two.zarr"),
               IngestOptions(workers=2, color_codec=codec))
        wall, cpu = time.perf_counter() - start, cpu_seconds() - cpu_start
        per_trial = wall / len(trials)
        print(f"\n2 workers, {len(trials)} trials: {wall:.2f} s wall, {per_trial:.2f} s per {duration:.0f} s trial"
              f" = {duration / per_trial:.2f}x real time (target >= 2x)")
        print(f"CPU time (this process and its workers): {cpu / len(trials):.2f} s per trial; two otherwise idle "
              f"cores would give at most {2 * duration * len(trials) / cpu:.2f}x real time")
        print(f"median floor {statistics.median(floors):.2f} s, median pipeline {statistics.median(pipes):.2f} s")
        accuracy(work / "two.zarr", trials)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
