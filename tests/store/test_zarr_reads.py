"""Parallel frame reads (uwlpd.store.zarr_reads) give exactly what zarr-python gives, and find
damage inside a read of many chunks."""

from __future__ import annotations

import multiprocessing
import os
import re
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zarr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from zarr.codecs import BloscCodec, Crc32cCodec, ZstdCodec

from uwlpd.errors import CorruptDataError, ReadThreadsError
from uwlpd.store import layout, zarr_direct, zarr_reads
from uwlpd.store.dataset import open_dataset
from uwlpd.store.examples import robot_arrays, robot_meta
from uwlpd.store.writer import DatasetWriter
from uwlpd.store.zarr_array import ZarrArray, frame_selection

FRAMES = 37
SHARD = 8
"""37 frames in shards of 8: four full shards and a partial last one (frames 32-36)."""

COMPRESSORS: dict[str, Any] = {
    "raw+crc32c": [Crc32cCodec()],
    "blosc-lz4+crc32c": [BloscCodec(cname="lz4", clevel=5, shuffle="noshuffle"), Crc32cCodec()],
    "blosc-zstd-shuffle+crc32c": [BloscCodec(cname="zstd", clevel=1, shuffle="shuffle"), Crc32cCodec()],
    "blosc-lz4-bitshuffle": [BloscCodec(cname="lz4", clevel=5, shuffle="bitshuffle")],
    "zstd+crc32c": [ZstdCodec(level=1), Crc32cCodec()],
}
CASES = [(name, chunk_frames) for name in sorted(COMPRESSORS) for chunk_frames in (1, 3)]
"""Chunks of 3 frames come in shards of 9; the last shard holds one frame of a partial chunk."""


def _frames(seed: int = 0) -> np.ndarray:
    """Smooth frames that compress, every third one noise that blosc stores as a plain copy."""
    rng = np.random.default_rng(seed)
    smooth = np.linspace(0, 3000, 24 * 20).reshape(24, 20)
    data = (smooth[None] + rng.integers(0, 8, (FRAMES, 24, 20))).astype(np.uint16)
    data[::3] = rng.integers(0, 65536, (len(data[::3]), 24, 20), dtype=np.uint16)
    data[17] = 0  # the fill value: zarr stores no chunk for it
    return data


@pytest.fixture(scope="module")
def arrays(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], zarr.Array[Any]]:
    """One array per compressor and chunk size, written by zarr-python."""
    root = tmp_path_factory.mktemp("reads")
    data = _frames()
    out = {}
    for name, chunk_frames in CASES:
        z = zarr.create_array(str(root / f"{name}-{chunk_frames}"), shape=data.shape, dtype=data.dtype,
                              chunks=(chunk_frames, 24, 20), shards=(SHARD if chunk_frames == 1 else 9, 24, 20),
                              compressors=COMPRESSORS[name], fill_value=0)
        z[...] = data
        out[name, chunk_frames] = zarr.open_array(str(root / f"{name}-{chunk_frames}"), mode="r")
    return out


@pytest.fixture
def parallel() -> Iterator[None]:
    """Every read of two chunks or more goes through three read threads."""
    saved = zarr_reads.PARALLEL_MIN_BYTES
    zarr_reads.PARALLEL_MIN_BYTES = 0
    zarr_reads.set_read_threads(3)
    zarr_direct.clear_index_cache()
    try:
        yield
    finally:
        zarr_reads.PARALLEL_MIN_BYTES = saved
        zarr_reads.set_read_threads(None)


def _same(direct: np.ndarray, reference: Any) -> None:
    reference = np.asarray(reference)
    assert direct.dtype == reference.dtype
    assert direct.shape == reference.shape
    assert direct.tobytes() == reference.tobytes()


frame_index = st.integers(-FRAMES, FRAMES - 1)
bound = st.none() | st.integers(-FRAMES - 3, FRAMES + 3)
slices = st.builds(slice, bound, bound, st.none() | st.integers(1, 9))
negative_slices = st.builds(slice, bound, bound, st.integers(-9, -1))
lists = st.lists(frame_index, min_size=1, max_size=40)
rests = st.sampled_from([(), (slice(2, 20),), (slice(None), 3), (Ellipsis, slice(1, 19, 4)), (5,)])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(CASES), first=slices | lists | frame_index, rest=rests)
def test_parallel_reads_equal_zarr(arrays: dict[tuple[str, int], zarr.Array[Any]], parallel: None,
                                   case: tuple[str, int], first: Any, rest: tuple[Any, ...]) -> None:
    z = arrays[case]
    handle = ZarrArray(z)
    key = (first, *rest) if rest else first
    assert frame_selection(key, z.shape) is not None
    # zarr-python takes a list only alone on axis 0; with more, numpy's answer on zarr's frames
    _same(handle[key], z[key] if not (rest and isinstance(first, list)) else z[...][key])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.sampled_from(CASES), first=negative_slices, rest=rests)
def test_negative_steps_equal_zarr_reversed(arrays: dict[tuple[str, int], zarr.Array[Any]], parallel: None,
                                            case: tuple[str, int], first: slice, rest: tuple[Any, ...]) -> None:
    """zarr-python reads no negative steps; the direct path gives numpy's answer on zarr's frames."""
    z = arrays[case]
    key = (first, *rest)
    _same(ZarrArray(z)[key], z[...][key])


@pytest.mark.parametrize("case", CASES)
def test_whole_array_and_shard_windows_equal_zarr(arrays: dict[tuple[str, int], zarr.Array[Any]],
                                                  parallel: None, case: tuple[str, int]) -> None:
    z = arrays[case]
    handle = ZarrArray(z)
    _same(handle[...], z[...])
    for start in range(0, FRAMES, 5):  # windows across shard boundaries and into the partial last shard
        _same(handle[start:start + 11], z[start:start + 11])


def test_reads_of_many_chunks_run_on_several_threads(arrays: dict[tuple[str, int], zarr.Array[Any]],
                                                     parallel: None, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: set[str] = set()
    real = zarr_reads.decode_chunk
    pool_decoded = threading.Event()

    def recording(*args: Any) -> None:
        name = threading.current_thread().name
        seen.add(name)
        if name.startswith("uwlpd-read"):
            pool_decoded.set()
        elif len(seen) == 1:  # this thread waits on its first chunk until a pool thread took a unit
            pool_decoded.wait(timeout=30)
        real(*args)

    monkeypatch.setattr(zarr_reads, "decode_chunk", recording)
    z = arrays["blosc-zstd-shuffle+crc32c", 1]
    _same(ZarrArray(z)[:], z[:])
    assert threading.current_thread().name in seen
    assert any(name.startswith("uwlpd-read") for name in seen)
    seen.clear()
    zarr_reads.PARALLEL_MIN_BYTES = 1 << 20  # the default: one small frame stays on this thread
    _same(ZarrArray(z)[4], z[4])
    assert seen == {threading.current_thread().name}


@pytest.mark.parametrize(("name", "frame"), [("blosc-lz4+crc32c", 4), ("blosc-lz4+crc32c", 3),
                                             ("raw+crc32c", 13), ("zstd+crc32c", 22)])
def test_damaged_chunk_inside_a_parallel_read(tmp_path: Path, parallel: None, name: str, frame: int) -> None:
    """A flipped byte in one chunk of a many-chunk read (compressed, or a plain copy read into
    place) is an error naming the shard file; frames 3 and 4 are noise and smooth."""
    data = _frames()
    z = zarr.create_array(str(tmp_path / "a"), shape=data.shape, dtype=data.dtype, chunks=(1, 24, 20),
                          shards=(SHARD, 24, 20), compressors=COMPRESSORS[name], fill_value=0)
    z[...] = data
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    shard, j = divmod(frame, SHARD)
    path = spec.shard_path(shard)
    fd = os.open(path, os.O_RDONLY)
    try:
        offset, nbytes = zarr_direct.shard_index(spec, fd, path)[j] or (0, 0)
    finally:
        os.close(fd)
    raw = bytearray(Path(path).read_bytes())
    raw[offset + nbytes // 2] ^= 0x04
    Path(path).write_bytes(bytes(raw))
    zarr_direct.clear_index_cache()
    handle = ZarrArray(zarr.open_array(str(tmp_path / "a"), mode="r"))
    for key in (slice(None), slice(frame - 2, frame + 9), [frame + 1, frame, 0]):
        with pytest.raises(CorruptDataError, match=rf"shard {re.escape(path)} is damaged: a chunk does not decode"):
            handle[key]
    others = [i for i in range(FRAMES) if i != frame]
    _same(handle[others], data[others])


def test_missing_committed_shard_inside_a_parallel_read(tmp_path: Path, parallel: None) -> None:
    arrays = robot_arrays(frames=3 * layout.SHARD_FRAMES + 5, height=12, width=16, seed=3)
    url = tmp_path / "ds.zarr"
    with DatasetWriter.create(url, {"name": "reads"}) as writer:
        writer.add_trial(robot_meta("t1", np.random.default_rng(0)), arrays)
    with open_dataset(url) as ds:
        depth = ds.trials["t1"].depth
        _same(depth[20:90], arrays["depth"][20:90])
        missing = url / layout.trial_path("t1") / "depth" / "c" / "1" / "0" / "0"
        missing.unlink()
        zarr_direct.clear_index_cache()
        with pytest.raises(CorruptDataError, match=rf"{re.escape(str(missing))} is damaged: the file is missing"):
            depth[20:90]
        _same(depth[70:], arrays["depth"][70:])


def _read_in_child(path: str, queue: Any) -> None:
    z = zarr.open_array(path, mode="r")
    queue.put(ZarrArray(z)[:].tobytes() == z[:].tobytes())


def test_reads_after_a_fork(arrays: dict[tuple[str, int], zarr.Array[Any]], parallel: None) -> None:
    """A child forked after the pool was made (a DataLoader worker) reads with a pool of its own."""
    z = arrays["blosc-lz4+crc32c", 1]
    _same(ZarrArray(z)[:], z[:])  # the parent's pool now exists
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_read_in_child, args=(str(z.store.root), queue))
    child.start()
    try:
        assert queue.get(timeout=60) is True
    finally:
        child.join(timeout=60)
    assert child.exitcode == 0


def test_read_threads_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(zarr_reads.READ_THREADS_ENV, "5")
    assert zarr_reads.read_threads() == 5
    zarr_reads.set_read_threads(2)
    try:
        assert zarr_reads.read_threads() == 2
    finally:
        zarr_reads.set_read_threads(None)
    for bad in ("0", "two", "-1"):
        monkeypatch.setenv(zarr_reads.READ_THREADS_ENV, bad)
        with pytest.raises(ReadThreadsError, match=zarr_reads.READ_THREADS_ENV):
            zarr_reads.read_threads()
    for value in (0, -2, 1.5, True):
        with pytest.raises(ReadThreadsError, match="positive integer"):
            zarr_reads.set_read_threads(value)  # type: ignore[arg-type]
