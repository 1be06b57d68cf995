"""Benchmark: one 15 s synthetic robot trial (450 frames, three streams, full resolution) to MCAP.

Target: generation in <= 2x the trial's duration on the 2-core reference machine.
Printed beside it, as a same-process baseline, the floor: writing the same number of frames
(already rendered) to MCAP, i.e. the cost of encoding and compression alone.

    .venv/bin/python tools/bench_synth.py [--frames 450] [--format mcap] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from uwlpd.meta import RobotVariables
from uwlpd.synth import Phenomena, RobotTrialParams, TrialRenderer, write_robot_trial
from uwlpd.synth.writers import WRITERS
from uwlpd.synth.writers.threaded import ThreadedWriter


def _floor_s(params: RobotTrialParams, out: Path, fmt: str) -> float:
    """Seconds to write ``params.frames`` frames of each stream, rendered once beforehand."""
    r = TrialRenderer(params)
    fs = r.frame(params.frames // 2)
    assert fs.rgb is not None and fs.depth_mm is not None and fs.thermal is not None
    path = out / ("floor.mcap" if fmt == "mcap" else "floor.bag" if fmt == "ros1" else "floor")
    start = time.perf_counter()
    writer = ThreadedWriter(WRITERS[fmt](path, r.rig.color.model, r.rig.thermal.model, params.topics))
    for k in range(params.frames):
        base = params.start_ns + k * 33_333_333
        writer.write_color(base, fs.rgb)
        writer.write_depth(base + 2_000_000, fs.depth_mm)
        writer.write_thermal(base + 11_000_000, fs.thermal)
    writer.close()
    return time.perf_counter() - start


def _cpu_s() -> float:
    """CPU seconds used so far by this process and its finished children (user + system)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=450)
    ap.add_argument("--format", default="mcap", choices=sorted(WRITERS))
    ap.add_argument("--workers", type=int, default=2, help="render processes (default: one per core here)")
    ap.add_argument("--out", type=Path, default=None, help="keep the outputs here (default: a temp dir)")
    args = ap.parse_args()
    params = RobotTrialParams(
        trial_id="bench",
        variables=RobotVariables(
            arm="right",
            source="bottle",
            target="fruit_bowl",
            fill=90,
            trajectory="hold",
            motion="high",
            collection="new",
        ),
        phenomena=Phenomena(spill=True, lid=True, late_onset=True, noise=True),
        frames=args.frames,
    )
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        floor = _floor_s(params, out, args.format)
        cpu0 = _cpu_s()
        start = time.perf_counter()
        trial = write_robot_trial(out, params, args.format, overwrite=True, workers=args.workers)
        gen = time.perf_counter() - start
        cpu = _cpu_s() - cpu0
        size_mb = sum(p.stat().st_size for p in trial.rglob("*") if p.is_file()) / 1e6
    duration = params.duration_s
    print(f"trial: {args.frames} frames x 3 streams, 640x480 color+depth, 640x512 thermal, {args.format}")
    print(f"render workers: {args.workers}, load average before: {os.getloadavg()[0]:.2f}")
    print(f"trial duration             {duration:8.2f} s")
    print(f"generation (render+write)  {gen:8.2f} s   = {gen / duration:.2f}x real time  (target <= 2.00x)")
    print(f"CPU time (all processes)   {cpu:8.2f} s   = {cpu / duration:.2f} CPU-s per trial-s")
    print(f"floor (write only)         {floor:8.2f} s   generation / floor = {gen / floor:.2f}")
    print(f"per frame                  {1000 * gen / args.frames:8.1f} ms   output {size_mb:.0f} MB")
    print("PASS" if gen <= 2 * duration else "FAIL: slower than 2x real time")


if __name__ == "__main__":
    main()
