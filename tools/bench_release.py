"""Benchmark: release hashing against ``sha256sum`` on the same files, in the same run.

Generates a dataset of a few hundred MB in a temporary directory, then times

- ``sha256sum`` over every file of the dataset store (one process, files from ``xargs``);
- :func:`uwlpd.release.hashing.hash_files` (the hashing ``release build`` and ``verify`` use),
  over the same files;
- a whole ``release build`` (copy, per-trial digests over decoded arrays, hashing, self-verify).

Every file is read once before timing so both hashers read from the page cache; each hasher runs
``--repeat`` times, alternating, and the best time counts. Usage::

    .venv/bin/python tools/bench_release.py [--trials 4] [--frames 64] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import uwlpd
from uwlpd.release import build_release
from uwlpd.release.hashing import FileTree, default_workers, hash_files
from uwlpd.store.examples import robot_arrays, robot_meta


def make_dataset(path: Path, trials: int, frames: int) -> None:
    """A dataset of ``trials`` robot trials of ``frames`` 480x640 frames (noisy, so it is large)."""
    rng = np.random.default_rng(0)
    with uwlpd.create_dataset(path, {"name": "bench-release"}) as writer:
        for i in range(trials):
            arrays = robot_arrays(frames, 480, 640, thermal_shape=(512, 640), seed=i)
            noise = np.random.default_rng(i).integers(0, 1 << 16, arrays["depth"].shape, dtype=np.uint16)
            arrays["depth"] = noise
            writer.add_trial(robot_meta(f"t{i:03d}", rng), arrays)


def files_of(root: Path) -> list[Path]:
    """Every file below ``root``, sorted."""
    return sorted(p for p in root.rglob("*") if p.is_file())


def warm(files: list[Path]) -> int:
    """Read every file once (page cache); return the total size in bytes."""
    total = 0
    for path in files:
        with open(path, "rb") as fh:
            while block := fh.read(1 << 22):
                total += len(block)
    return total


def time_sha256sum(root: Path) -> float:
    """Seconds for ``sha256sum`` over every file below ``root``."""
    start = time.perf_counter()
    find = subprocess.Popen(["find", str(root), "-type", "f", "-print0"], stdout=subprocess.PIPE)
    subprocess.run(["xargs", "-0", "sha256sum"], stdin=find.stdout, stdout=subprocess.DEVNULL, check=True)
    find.wait()
    return time.perf_counter() - start


def time_uwlpd(root: Path, workers: int) -> float:
    """Seconds for :func:`hash_files` over every file below ``root``."""
    tree = FileTree.at(root)
    start = time.perf_counter()
    sizes = tree.sizes()
    hash_files(tree, sizes, sizes=sizes, workers=workers)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--frames", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=default_workers())
    args = parser.parse_args()
    if shutil.which("sha256sum") is None:
        raise SystemExit("sha256sum is not installed (coreutils)")
    with tempfile.TemporaryDirectory(prefix="bench-release-") as tmp:
        store = Path(tmp) / "ds.zarr"
        start = time.perf_counter()
        make_dataset(store, args.trials, args.frames)
        files = files_of(store)
        size = warm(files)
        made_s = time.perf_counter() - start
        print(f"data: {len(files)} files, {size / 1e6:.0f} MB (generated in {made_s:.1f} s)")
        print(f"cores: {os.cpu_count()}, uwlpd hashing threads: {args.workers}")
        coreutils, ours, single = [], [], []
        for _ in range(args.repeat):
            coreutils.append(time_sha256sum(store))
            ours.append(time_uwlpd(store, args.workers))
            single.append(time_uwlpd(store, 1))
        best_c, best_u, best_1 = min(coreutils), min(ours), min(single)
        print(f"sha256sum:                 {best_c:6.2f} s  {size / best_c / 1e6:7.0f} MB/s")
        print(f"uwlpd hash_files:          {best_u:6.2f} s  {size / best_u / 1e6:7.0f} MB/s")
        print(f"uwlpd hash_files, 1 thread:{best_1:6.2f} s  {size / best_1 / 1e6:7.0f} MB/s")
        print(f"ratio (uwlpd speed / sha256sum speed): {best_c / best_u:.2f}x  (target >= 0.5x)")
        start = time.perf_counter()
        build_release(store, Path(tmp) / "release", "1.0.0", workers=args.workers)
        build_s = time.perf_counter() - start
        print(f"release build (copy + digests of decoded arrays + sha256 + verify): {build_s:.1f} s, "
              f"{size / build_s / 1e6:.0f} MB/s of store")


if __name__ == "__main__":
    main()
