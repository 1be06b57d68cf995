"""Storage benchmark: one 640x480 robot trial through each backend, against np.save/np.load.

Writes one trial (450 frames by default) with :class:`uwlpd.store.writer.DatasetWriter` to a
Zarr directory and to an HDF5 file, reads it back with :func:`uwlpd.store.dataset.open_dataset`
and prints, for each backend and for a ``np.save`` + ``np.load(mmap_mode="r")`` baseline on the
same arrays measured in the same process:

- write MB/s (uncompressed bytes / s) and its ratio to ``np.save``,
- compression ratio of every array (uncompressed / stored bytes),
- sequential read MB/s (every array, 32 frames at a time, each read an array in memory: the
  store's read returns one, a memory map's slice is copied with ``np.array``), and the same with
  a further ``np.array`` copy of every store's read (how this benchmark measured before),
- random reads/s: color + ``labels/liquid`` of one random frame per read, and the ratio to mmap.

A ``zarr-python`` row writes and reads the same layout through zarr-python's own ``z[...]``
(measured once), to show what the direct paths of :mod:`uwlpd.store.zarr_direct` save. The
contenders take turns within each try, so a change in machine load hits all of them alike;
the best try counts. All reads come from the page cache (the files were just written).

The arrays are made by :func:`realistic_trial`, not :func:`uwlpd.store.examples.robot_arrays`,
whose noise-free depth planes compress ~250x (``--data example`` to see).

Everything happens in a temporary directory (``--dir``, default the system's) that is removed
at the end. Run::

    .venv/bin/python tools/bench_store.py            # the table (~1.5 min on 2 cores)
    .venv/bin/python tools/bench_store.py --codecs   # and the codec candidates per array
    .venv/bin/python tools/bench_store.py --backends zarr --per-array   # and each array's reads
"""

from __future__ import annotations

import abc
import argparse
import os
import platform
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uwlpd.store import layout
from uwlpd.store.dataset import open_dataset
from uwlpd.store.examples import FRAME_PERIOD_NS, START_NS, robot_arrays, robot_meta
from uwlpd.store.writer import DatasetWriter

BIG_ARRAYS = ("color", "depth", "thermal", "labels/liquid", "labels/valid")
BLOCK = layout.SHARD_FRAMES


# --- data -------------------------------------------------------------------------------------


DISPARITY_MM = 285_000.0
"""Depth (mm) times disparity (sensor units) of a PrimeSense-like structured-light camera:
depth comes in steps of z**2 / 285000 mm (3.5 mm at 1 m, 14 mm at 2 m), as measured on the
real frames in ``../shared/data/rgbd-primesense``."""


def realistic_trial(
    frames: int = 450, height: int = 480, width: int = 640, thermal_shape: tuple[int, int] = (512, 640),
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """A robot trial whose arrays compress like camera data.

    - depth (mm): a table tilted away from the camera, a wall, a bowl and a moving cup, seen
      through disparity quantization (:data:`DISPARITY_MM`) with blotchy disparity noise and
      ~10 % holes (blobs, the cup's shadow, the left border), like PrimeSense depth;
    - color: a smooth texture with the same objects and sigma 3 noise, JPEG-compressed at
      quality 92 and decoded, as color streams usually arrive;
    - thermal (cK): room temperature with vignetting, column pattern noise, sigma 5 cK
      (50 mK) noise and warm liquid;
    - liquid and valid masks.

    Returns:
        Arrays of :func:`uwlpd.store.examples.robot_arrays`' names, shapes and dtypes.
    """
    import cv2

    rng = np.random.default_rng(seed)
    th, tw = thermal_shape
    bank = 8
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    sy, sx = 480.0 / height, 640.0 / width
    table = 700.0 + 0.9 * yy * sy + 0.3 * xx * sx
    scene = np.where(table > 1250, 1700.0 + 0.4 * xx * sx, table)
    bowl = ((xx - 0.52 * width) / (0.19 * width)) ** 2 + ((yy - 0.69 * height) / (0.125 * height)) ** 2 < 1
    scene = np.where(bowl, scene - 90, scene).astype(np.float32)
    blotches = rng.standard_normal((bank, height // 4 + 1, width // 4 + 1), dtype=np.float32) * 0.35
    disparity_noise = blotches.repeat(4, axis=1).repeat(4, axis=2)[:, :height, :width]
    disparity_noise += rng.standard_normal((bank, height, width), dtype=np.float32) * 0.1
    blobs = rng.random((bank, height // 8 + 1, width // 8 + 1)) < 0.08
    holes = blobs.repeat(8, axis=1).repeat(8, axis=2)[:, :height, :width]
    holes[:, :, : max(1, width // 80)] = True
    tex = 40 * np.sin(xx / 23.0) * np.sin(yy / 31.0) + 25 * np.sin((xx + 2 * yy) / 57.0)
    base_color = np.stack([120 + tex, 110 + 0.8 * tex, 90 + 0.5 * tex], axis=-1)
    base_color[bowl] = base_color[bowl] * 0.6 + np.array([20, 20, 80], np.float32)
    color_noise = (3 * rng.standard_normal((bank, height, width, 3), dtype=np.float32)).round()
    color_noise = color_noise.astype(np.int16)
    base_color_i16 = base_color.round().astype(np.int16)
    tyy, txx = np.mgrid[0:th, 0:tw].astype(np.float32)
    vignette = 29515 + 60 * np.cos((txx / tw - 0.5) * np.pi) * np.cos((tyy / th - 0.5) * np.pi)
    vignette += 3 * rng.standard_normal(tw, dtype=np.float32)[None, :]
    thermal_noise = (5 * rng.standard_normal((bank, th, tw), dtype=np.float32)).round().astype(np.int16)
    base_thermal = vignette.round().astype(np.int16)
    warm = (32815 + 30 * np.sin(txx / 17)).astype(np.uint16)

    valid = np.ones((frames, height, width), np.uint8)
    valid[:, :, : width // 26] = 0
    valid[:, -height // 30:, :] = 0
    out = {
        "time_ns": START_NS + FRAME_PERIOD_NS * np.arange(frames, dtype=np.int64),
        "color": np.empty((frames, height, width, 3), np.uint8),
        "depth": np.empty((frames, height, width), np.uint16),
        "thermal": np.empty((frames, th, tw), np.uint16),
        "labels/liquid": np.zeros((frames, height, width), np.uint8),
        "labels/valid": valid,
    }
    cup_color = np.array([200, 60, 50], np.int16)
    shadow = max(2, width // 50)
    for t in range(frames):
        k = t % bank
        cx = (0.39 + 0.09 * t / max(frames - 1, 1)) * width
        cy = (0.31 + 0.04 * np.sin(t / 40)) * height
        cup = ((xx - cx) / (0.07 * width)) ** 2 + ((yy - cy) / (0.15 * height)) ** 2 < 1
        fill = t / max(frames - 1, 1)
        liquid = bowl & ((((xx - 0.52 * width) / (0.16 * width)) ** 2
                          + ((yy - 0.70 * height) / (0.094 * height)) ** 2) < fill)
        if t > frames // 8:
            liquid |= (np.abs(xx - cx - 0.06 * width) < 6) & (yy > cy) & (yy < 0.69 * height)
        z = np.where(cup, 560 + 0.2 * (yy - cy), scene)
        disparity = np.maximum(np.round(DISPARITY_MM / z + disparity_noise[k]), 1)
        depth = np.round(DISPARITY_MM / disparity).astype(np.uint16)
        depth[holes[k] | (np.roll(cup, shadow, axis=1) & ~cup)] = 0
        out["depth"][t] = depth
        color = base_color_i16 + color_noise[k]
        color[cup] = cup_color + color_noise[k][cup]
        jpeg = cv2.imencode(".jpg", np.clip(color, 0, 255).astype(np.uint8), [cv2.IMWRITE_JPEG_QUALITY, 92])[1]
        out["color"][t] = cv2.imdecode(jpeg, cv2.IMREAD_UNCHANGED)
        out["labels/liquid"][t] = liquid & (valid[t] == 1)
        thermal = (base_thermal + thermal_noise[k]).astype(np.uint16)
        rows = min(th, height)
        hot = np.zeros((th, tw), bool)
        hot[:rows, : min(tw, width)] = liquid[:rows, : min(tw, width)]
        thermal[hot] = warm[hot] + thermal_noise[k][hot].astype(np.uint16)
        out["thermal"][t] = thermal
    return out


# --- measuring --------------------------------------------------------------------------------


@dataclass
class Result:
    """One row of the table."""

    name: str
    write_mb_s: float = 0.0
    ratios: dict[str, float] = field(default_factory=dict)
    seq_mb_s: float = 0.0
    seq_copy_mb_s: float = 0.0
    random_per_s: float = 0.0


def du(path: str) -> int:
    """Bytes in the files below ``path`` (or of the file ``path``)."""
    if os.path.isfile(path):
        return os.path.getsize(path)
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(path) for f in files)


def zarr_array_bytes(directory: str) -> int:
    """Bytes of a Zarr array's chunks and shards (its ``zarr.json`` aside)."""
    return du(directory) - os.path.getsize(os.path.join(directory, "zarr.json"))


def sequential_seconds(arrays: dict[str, Any], copy: bool = False) -> float:
    """Seconds to read every array ``BLOCK`` frames at a time into an array in memory.

    A memory map's slice is only a view of the file, so ``np.array`` copies it (the one copy a
    mapped read needs); a store's read already returns a new array, which ``copy`` copies again.
    """
    start = time.perf_counter()
    for a in arrays.values():
        for s in range(0, a.shape[0], BLOCK):
            block = a[s:s + BLOCK]
            if copy or isinstance(block, np.memmap):
                np.array(block)
    return time.perf_counter() - start


def random_rate(read: Callable[[int], Any], picks: list[int]) -> float:
    """Reads per second of ``read(frame)`` over ``picks``."""
    start = time.perf_counter()
    for i in picks:
        read(i)
    return len(picks) / (time.perf_counter() - start)


# --- the contenders ---------------------------------------------------------------------------


class Contender(abc.ABC):
    """One way of storing the trial: write it, then open it for reading."""

    name: str
    tries = 1_000_000
    """At most this many tries of each measurement (slow contenders try fewer times)."""

    def __init__(self, data: dict[str, np.ndarray], work: str) -> None:
        self.data = data
        self.work = work

    @abc.abstractmethod
    def write(self) -> None:
        """Write every array (timed)."""

    @abc.abstractmethod
    def remove(self) -> None:
        """Delete what :meth:`write` wrote."""

    @abc.abstractmethod
    def open(self) -> tuple[dict[str, Any], Callable[[int], Any]]:
        """The big arrays by name, and a read of color + ``labels/liquid`` of frame ``i``."""

    @abc.abstractmethod
    def ratios(self) -> dict[str, float]:
        """Compression ratio of each big array."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release what :meth:`open` opened."""


class Npy(Contender):
    """``np.save`` per array; reads through ``np.load(mmap_mode="r")`` and an ``np.array`` copy."""

    name = "np.save / mmap"

    def _file(self, name: str) -> str:
        return os.path.join(self.work, "npy", name.replace("/", "_") + ".npy")

    def write(self) -> None:
        for name, array in self.data.items():
            np.save(self._file(name), array)

    def remove(self) -> None:
        shutil.rmtree(os.path.join(self.work, "npy"), ignore_errors=True)
        os.makedirs(os.path.join(self.work, "npy"))

    def open(self) -> tuple[dict[str, Any], Callable[[int], Any]]:
        maps = {name: np.load(self._file(name), mmap_mode="r") for name in BIG_ARRAYS}
        color, liquid = maps["color"], maps["labels/liquid"]
        return maps, lambda i: (np.array(color[i]), np.array(liquid[i]))

    def ratios(self) -> dict[str, float]:
        return dict.fromkeys(BIG_ARRAYS, 1.0)


class Uwlpd(Contender):
    """:class:`DatasetWriter` and :func:`open_dataset` with one backend."""

    def __init__(self, data: dict[str, np.ndarray], work: str, kind: str) -> None:
        super().__init__(data, work)
        self.kind = kind
        self.name = f"uwlpd {kind}"
        self.tries = 2 if kind == "hdf5" else self.tries
        self.url = os.path.join(work, "bench.zarr" if kind == "zarr" else "bench.h5")
        self.meta = robot_meta("bench-0001", np.random.default_rng(0))
        self.ds: Any = None

    def write(self) -> None:
        with DatasetWriter.create(self.url, {"name": "bench"}, format=self.kind, overwrite=True) as writer:
            writer.add_trial(self.meta, self.data)

    def remove(self) -> None:
        _remove(self.url)

    def open(self) -> tuple[dict[str, Any], Callable[[int], Any]]:
        self.ds = open_dataset(self.url)
        trial = self.ds.trials[self.meta.trial_id]
        color, liquid = trial.color, trial.labels.liquid
        return {name: trial[name] for name in BIG_ARRAYS}, lambda i: (color[i], liquid[i])

    def ratios(self) -> dict[str, float]:
        group = layout.trial_path(self.meta.trial_id)
        if self.kind == "zarr":
            return {n: self.data[n].nbytes / zarr_array_bytes(os.path.join(self.url, group, n))
                    for n in BIG_ARRAYS}
        import h5py

        with h5py.File(self.url, "r") as f:
            return {n: self.data[n].nbytes / f[f"{group}/{n}"].id.get_storage_size() for n in BIG_ARRAYS}

    def close(self) -> None:
        if self.ds is not None:
            self.ds.close()


class ZarrPython(Contender):
    """The default layout written and read by zarr-python itself (``z[a:b] = block``, ``z[i]``)."""

    name = "zarr-python"
    tries = 1

    def __init__(self, data: dict[str, np.ndarray], work: str) -> None:
        super().__init__(data, work)
        self.root = os.path.join(work, "plain.zarr")

    def write(self) -> None:
        import zarr

        from uwlpd.store.zarr_backend import zarr_compressor

        group = zarr.open_group(self.root, mode="w")
        for name, array in self.data.items():
            spec = layout.TRIAL_ARRAYS[name]
            codec = zarr_compressor(spec.codec)
            z = group.create_array(name, shape=array.shape, dtype=array.dtype, fill_value=0,
                                   chunks=spec.chunk_shape(array.shape), shards=spec.shard_shape(array.shape),
                                   compressors=[codec] if codec is not None else None)
            for s in range(0, array.shape[0], BLOCK):
                z[s:s + BLOCK] = array[s:s + BLOCK]

    def remove(self) -> None:
        _remove(self.root)

    def open(self) -> tuple[dict[str, Any], Callable[[int], Any]]:
        import zarr

        group = zarr.open_group(self.root, mode="r")
        arrays = {name: group[name] for name in BIG_ARRAYS}
        color, liquid = arrays["color"], arrays["labels/liquid"]
        return arrays, lambda i: (color[i], liquid[i])

    def ratios(self) -> dict[str, float]:
        return {n: self.data[n].nbytes / zarr_array_bytes(os.path.join(self.root, n)) for n in BIG_ARRAYS}


def _remove(path: str) -> None:
    if os.path.isdir(path):
        shutil.rmtree(path)
    elif os.path.exists(path):
        os.remove(path)


def measure(contenders: list[Contender], repeats: int, reads: int, seed: int) -> list[Result]:
    """Every measurement, the contenders taking turns in each try; the best try counts."""
    nbytes = sum(a.nbytes for a in contenders[0].data.values())
    results = {c.name: Result(c.name) for c in contenders}
    for attempt in range(repeats):
        for c in contenders:
            if attempt < c.tries:
                c.remove()
                os.sync()
                start = time.perf_counter()
                c.write()
                rate = nbytes / (time.perf_counter() - start) / 1e6
                results[c.name].write_mb_s = max(results[c.name].write_mb_s, rate)
    opened = {c.name: c.open() for c in contenders}
    for c in contenders:
        results[c.name].ratios = c.ratios()
    big = sum(contenders[0].data[n].nbytes for n in BIG_ARRAYS)
    frames = contenders[0].data["color"].shape[0]
    rng = np.random.default_rng(seed)
    for attempt in range(repeats):
        picks = rng.integers(0, frames, reads).tolist()
        for c in contenders:
            if attempt < c.tries:
                arrays, read = opened[c.name]
                if attempt == 0:
                    random_rate(read, picks[:50])
                r = results[c.name]
                r.seq_mb_s = max(r.seq_mb_s, big / sequential_seconds(arrays) / 1e6)
                r.seq_copy_mb_s = max(r.seq_copy_mb_s, big / sequential_seconds(arrays, copy=True) / 1e6)
                r.random_per_s = max(r.random_per_s, random_rate(read, picks))
    for c in contenders:
        c.close()
    return [results[c.name] for c in contenders]


# --- codec candidates -------------------------------------------------------------------------

K = 1024
CANDIDATES: dict[str, list[tuple[str, int, str, int]]] = {
    "color": [("lz4", 5, "noshuffle", 0), ("lz4", 1, "noshuffle", 0), ("blosclz", 5, "noshuffle", 0),
              ("lz4", 5, "bitshuffle", 0), ("zstd", 1, "noshuffle", 256 * K)],
    "depth": [("lz4", 9, "shuffle", 0), ("lz4", 5, "shuffle", 0), ("lz4", 9, "bitshuffle", 0),
              ("zstd", 1, "shuffle", 256 * K), ("zstd", 1, "shuffle", 0), ("zstd", 1, "bitshuffle", 256 * K),
              ("zstd", 2, "shuffle", 256 * K), ("lz4hc", 1, "shuffle", 0), ("lz4hc", 3, "shuffle", 0)],
    "thermal": [("lz4", 9, "shuffle", 0), ("lz4", 5, "shuffle", 0), ("lz4", 9, "bitshuffle", 0),
                ("zstd", 1, "shuffle", 256 * K), ("zstd", 1, "shuffle", 0), ("zstd", 1, "bitshuffle", 256 * K),
                ("zstd", 2, "shuffle", 256 * K)],
    "labels/liquid": [("blosclz", 9, "noshuffle", 0), ("blosclz", 5, "noshuffle", 0), ("lz4", 9, "noshuffle", 0),
                      ("lz4", 1, "noshuffle", 0), ("zstd", 1, "noshuffle", 0),
                      ("zstd", 1, "bitshuffle", 0), ("plain-zstd", 1, "noshuffle", 0)],
}
"""Blosc (cname, clevel, shuffle, blocksize; 0 = blosc's choice) tried per array, the default
layout's first; ``plain-zstd`` is zstd without blosc."""


REAL_FRAMES = {"depth": "rgbd-primesense/depth", "thermal": "thermal-optris-raw16"}
"""Folders of real 16-bit PNG frames in ``../shared/data`` whose ratio the codec table adds."""


def real_frames(name: str) -> list[np.ndarray]:
    """The real frames of array ``name`` (none when ``../shared/data`` is absent)."""
    import glob

    import cv2

    folder = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", REAL_FRAMES.get(name, "-"))
    return [np.ascontiguousarray(cv2.imread(p, cv2.IMREAD_UNCHANGED)) for p in sorted(glob.glob(f"{folder}/*.png"))]


def codec_table(data: dict[str, np.ndarray], frames: int = 64) -> str:
    """Ratio (on the benchmark's frames and on real ones), encode MB/s on the shard pool's thread
    count and decode time of each candidate."""
    from concurrent.futures import ThreadPoolExecutor

    import numcodecs

    from uwlpd.store.zarr_backend import worker_count

    lines = ["| array | codec | ratio | ratio real | encode MB/s | decode us/frame |", "|---|---|---|---|---|---|"]
    rng = np.random.default_rng(0)
    for name, candidates in CANDIDATES.items():
        chunks = [np.ascontiguousarray(f) for f in data[name][:frames]]
        nbytes = sum(c.nbytes for c in chunks)
        real = real_frames(name)
        for cname, clevel, shuffle, blocksize in candidates:
            codec: Any = (numcodecs.Zstd(level=clevel) if cname == "plain-zstd" else numcodecs.Blosc(
                cname, clevel, {"noshuffle": 0, "shuffle": 1, "bitshuffle": 2}[shuffle],
                blocksize=blocksize, typesize=chunks[0].dtype.itemsize))
            real_ratio = (f"{sum(r.nbytes for r in real) / sum(len(codec.encode(r)) for r in real):.2f}"
                          if real else "-")
            with ThreadPoolExecutor(worker_count()) as pool:
                seconds = []
                for _ in range(2):
                    start = time.perf_counter()
                    encoded = list(pool.map(codec.encode, chunks))
                    seconds.append(time.perf_counter() - start)
            out = np.empty_like(chunks[0])
            picks = rng.integers(0, len(chunks), 200).tolist()
            start = time.perf_counter()
            for i in picks:
                codec.decode(encoded[i], out=out)
            decode_us = (time.perf_counter() - start) / len(picks) * 1e6
            label = "zstd (no blosc)" if cname == "plain-zstd" else f"blosc {cname} {clevel} {shuffle}"
            label += f", {blocksize // K} KiB blocks" if blocksize else ""
            lines.append(f"| {name} | {label} | {nbytes / sum(len(e) for e in encoded):.2f} | {real_ratio} | "
                         f"{nbytes / min(seconds) / 1e6:,.0f} | {decode_us:,.0f} |")
    return "\n".join(lines)


def checksum_table(data: dict[str, np.ndarray], repeats: int = 5) -> str:
    """GB/s of the checksums a write and a shard's first read compute, on the color array's bytes (one
    thread, best of ``repeats``): the commit record's CRC-32 (ISA-L, as ``uwlpd.store.checksum`` uses,
    against zlib's) and the chunks' crc32c."""
    import zlib

    import crc32c
    from isal import isal_zlib

    view = memoryview(np.ascontiguousarray(data["color"][:32])).cast("B")
    lines = ["| checksum | GB/s |", "|---|---|"]
    for label, crc in (("CRC-32, isal (commit records)", isal_zlib.crc32), ("CRC-32, zlib", zlib.crc32),
                       ("crc32c, crc32c package (chunks)", crc32c.crc32c)):
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            crc(view)
            best = min(best, time.perf_counter() - start)
        lines.append(f"| {label} | {view.nbytes / best / 1e9:.1f} |")
    return "\n".join(lines)


def per_array_table(data: dict[str, np.ndarray], work: str, frames: int = 160, repeats: int = 5) -> str:
    """Microseconds per frame of 32-frame reads of each array of the Zarr layout, on one and on
    two read threads, against the memory map's copy (the first ``frames`` frames, best try)."""
    from uwlpd.store import zarr_reads

    part = {name: array[:frames] for name, array in data.items()}
    npy, zarr = Npy(part, os.path.join(work, "per-array")), Uwlpd(part, os.path.join(work, "per-array"), "zarr")
    os.makedirs(npy.work, exist_ok=True)
    for c in (npy, zarr):
        c.remove()
        c.write()
    maps, stores = npy.open()[0], zarr.open()[0]

    def us(array: Any) -> float:
        return min(sequential_seconds({"a": array}) for _ in range(repeats)) / frames * 1e6

    lines = ["| array | mmap us/frame | 1 thread | x mmap | 2 threads | x mmap |", "|---|---|---|---|---|---|"]
    try:
        for name in BIG_ARRAYS:
            cells = [name, f"{us(maps[name]):,.0f}"]
            for threads in (1, 2):
                zarr_reads.set_read_threads(threads)
                mapped, read = us(maps[name]), us(stores[name])
                cells += [f"{read:,.0f}", f"{mapped / read:.2f}"]
            lines.append("| " + " | ".join(cells) + " |")
    finally:
        zarr_reads.set_read_threads(None)
        zarr.close()
    return "\n".join(lines)


# --- report -----------------------------------------------------------------------------------


def table(rows: list[Result], baseline: Result) -> str:
    """The results as a Markdown table."""
    short = {"color": "color", "depth": "depth", "thermal": "thermal", "labels/liquid": "liquid",
             "labels/valid": "valid"}
    head = ["", "write MB/s", "x np.save", *(f"ratio {short[n]}" for n in BIG_ARRAYS), "seq read MB/s",
            "x mmap", "x mmap, + a copy", "random reads/s", "x mmap"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r.name, f"{r.write_mb_s:,.0f}", f"{r.write_mb_s / baseline.write_mb_s:.2f}",
                 *(f"{r.ratios[n]:.1f}" for n in BIG_ARRAYS), f"{r.seq_mb_s:,.0f}",
                 f"{r.seq_mb_s / baseline.seq_mb_s:.2f}", f"{r.seq_copy_mb_s / baseline.seq_mb_s:.2f}",
                 f"{r.random_per_s:,.0f}",
                 f"{r.random_per_s / baseline.random_per_s:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _load() -> str:
    try:
        return " ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def _cpu_pressure() -> str:
    """The host's CPU pressure stall, "some" (share of time a task waited for a CPU), avg10/avg60."""
    try:
        with open("/proc/pressure/cpu") as fh:
            fields = dict(kv.split("=") for kv in fh.readline().split()[1:])
        return f"{fields['avg10']} % / {fields['avg60']} %"
    except (OSError, KeyError, ValueError):
        return "unknown"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=450)
    parser.add_argument("--reads", type=int, default=1000, help="random reads per try (>= 500)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="tries per measurement (HDF5: at most 2, zarr-python: 1); the best counts")
    parser.add_argument("--data", choices=("realistic", "example"), default="realistic",
                        help="realistic_trial() here, or uwlpd.store.examples.robot_arrays()")
    parser.add_argument("--backends", default="zarr,hdf5,zarr-python")
    parser.add_argument("--dir", default=None, help="parent of the temporary directory (local disk)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--codecs", action="store_true",
                        help="also compare codec candidates per array, and the checksums")
    parser.add_argument("--per-array", action="store_true",
                        help="also time 32-frame reads of each Zarr array on 1 and 2 read threads")
    parser.add_argument("--zarr-config", default=None, metavar="WORKERS,CONCURRENCY",
                        help="zarr.config threading.max_workers and async.concurrency (zarr-python row)")
    args = parser.parse_args(argv)
    if args.zarr_config:
        import zarr

        workers, concurrency = (int(v) for v in args.zarr_config.split(","))
        zarr.config.set({"threading.max_workers": workers, "async.concurrency": concurrency})

    start = time.perf_counter()
    make = realistic_trial if args.data == "realistic" else robot_arrays
    data = make(args.frames, 480, 640, thermal_shape=(512, 640), seed=args.seed)
    print(f"load average {_load()}, CPU pressure (avg10 / avg60) {_cpu_pressure()} at the start")
    print(f"{_cpu_model()}, {os.cpu_count()} CPUs, python {platform.python_version()}; "
          f"{args.data} data, {args.frames} frames, generated in {time.perf_counter() - start:.1f} s; "
          f"{sum(a.nbytes for a in data.values()) / 1e6:,.0f} MB uncompressed")
    with tempfile.TemporaryDirectory(prefix="uwlpd-bench-", dir=args.dir) as work:
        warm = [os.path.join(work, f"warm-{i}.npy") for i in range(len(data))]
        for path, array in zip(warm, data.values(), strict=True):  # first touch of page-cache memory
            np.save(path, array)
        for path in warm:
            os.remove(path)
        contenders: list[Contender] = [Npy(data, work)]
        for kind in args.backends.split(","):
            contenders.append(ZarrPython(data, work) if kind == "zarr-python" else Uwlpd(data, work, kind))
        rows = measure(contenders, args.repeats, args.reads, args.seed)
        per_array = per_array_table(data, work) if args.per_array else ""
    baseline = rows[0]
    print()
    print(table(rows, baseline))
    if per_array:
        print()
        print(per_array)
    if args.codecs:
        print()
        print(codec_table(data))
        print()
        print(checksum_table(data))
    print(f"\ntotal {time.perf_counter() - start:.0f} s; load average {_load()}, "
          f"CPU pressure {_cpu_pressure()} at the end")


if __name__ == "__main__":
    main()
