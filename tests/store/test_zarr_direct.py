"""The direct shard paths give exactly what zarr-python gives, and write what it reads."""

from __future__ import annotations

import os
import re
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zarr
from zarr.codecs import BloscCodec, Crc32cCodec, ZstdCodec

from uwlpd.errors import CorruptDataError, LayoutError, WriteError
from uwlpd.store import layout, zarr_chunks, zarr_direct, zarr_reads
from uwlpd.store.dataset import open_dataset
from uwlpd.store.examples import robot_arrays, robot_meta
from uwlpd.store.writer import DatasetWriter
from uwlpd.store.zarr_array import ZarrArray, frame_selection
from uwlpd.store.zarr_backend import ShardedArrayWriter, ShardPool

FRAMES = 11
SHARD = 4
"""11 frames in shards of 4: two full shards and a partial last one (frames 8-10)."""

COMPRESSORS: dict[str, Any] = {
    "raw": None,
    "blosc-lz4": [BloscCodec(cname="lz4", clevel=5, shuffle="noshuffle")],
    "blosc-zstd-shuffle": [BloscCodec(cname="zstd", clevel=1, shuffle="shuffle")],
    "blosc-zstd-bitshuffle": [BloscCodec(cname="zstd", clevel=1, shuffle="bitshuffle")],
    "zstd": [ZstdCodec(level=1)],
    "raw+crc32c": [Crc32cCodec()],  # uwlpd writes a crc32c after every chunk
    "blosc-lz4+crc32c": [BloscCodec(cname="lz4", clevel=5, shuffle="noshuffle"), Crc32cCodec()],
    "zstd+crc32c": [ZstdCodec(level=1), Crc32cCodec()],
}

KEYS: list[Any] = [
    0, 3, 4, 10, -1, -11, np.int64(7),
    slice(None), slice(2, 9), slice(1, 11, 3), slice(0, 11, 4), slice(3, 6), slice(9, 100),
    slice(5, 5), slice(-4, None), slice(None, None, 2),
    Ellipsis, (), (2,), (2, slice(1, 3)), (slice(2, 10), 1), (slice(None, None, 5), Ellipsis, 0),
    (-2, slice(None), slice(None, None, 2)),
]


def _frames(shape: tuple[int, ...], dtype: str, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    info = np.iinfo(dtype) if np.dtype(dtype).kind in "iu" else None
    if info is None:
        return rng.standard_normal(shape).astype(dtype)
    smooth = np.linspace(0, min(info.max, 2000), int(np.prod(shape[1:]))).reshape(shape[1:])
    data = smooth[None] + rng.integers(0, 20, shape)
    return data.astype(dtype)


def _zarr_array(path: Path, data: np.ndarray, compressors: Any, fill_value: Any = 0,
                chunk_frames: int = 1, write: bool = True) -> zarr.Array[Any]:
    z = zarr.create_array(
        str(path), shape=data.shape, dtype=data.dtype, chunks=(chunk_frames, *data.shape[1:]),
        shards=(SHARD, *data.shape[1:]), compressors=compressors, fill_value=fill_value,
    )
    if write:
        z[...] = data
    return z


def _lz4_ratio(frame: np.ndarray) -> float:
    import numcodecs

    return frame.nbytes / len(numcodecs.Blosc("lz4", 5, 0).encode(np.ascontiguousarray(frame)))


def _same(direct: np.ndarray, reference: Any) -> None:
    reference = np.asarray(reference)
    assert direct.dtype == reference.dtype
    assert direct.shape == reference.shape
    assert direct.tobytes() == reference.tobytes()


def _index(spec: zarr_direct.ShardLayout, shard: int) -> list[tuple[int, int] | None]:
    path = spec.shard_path(shard)
    fd = os.open(path, os.O_RDONLY)
    try:
        return zarr_direct.shard_index(spec, fd, path)
    finally:
        os.close(fd)


@pytest.fixture(autouse=True)
def _fresh_index_cache() -> None:
    zarr_direct.clear_index_cache()


# --- reading --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(COMPRESSORS))
@pytest.mark.parametrize(("shape", "dtype"), [((FRAMES, 6, 5), "uint16"), ((FRAMES, 4, 5, 3), "uint8"),
                                              ((FRAMES, 3), "float32"), ((FRAMES,), "int64")])
def test_reads_equal_zarr(tmp_path: Path, name: str, shape: tuple[int, ...], dtype: str) -> None:
    z = _zarr_array(tmp_path / "a", _frames(shape, dtype), COMPRESSORS[name])
    handle = ZarrArray(zarr.open_array(str(tmp_path / "a"), mode="r"))
    assert handle.direct
    for key in KEYS:
        if isinstance(key, tuple) and len(key) > len(shape):
            continue
        _same(handle[key], z[key])


@pytest.mark.parametrize("name", sorted(COMPRESSORS))
def test_empty_chunks_and_missing_shards_read_as_fill(tmp_path: Path, name: str) -> None:
    data = _frames((FRAMES, 6, 5), "uint16")
    data[1] = 7
    data[5] = 7
    data[8:] = 7
    z = _zarr_array(tmp_path / "a", data, COMPRESSORS[name], fill_value=7)
    assert sorted(os.listdir(tmp_path / "a" / "c")) == ["0", "1"]  # frames 8-10: fill only, no file
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    assert _index(spec, 1)[1] is None  # frame 5 is not stored
    handle = ZarrArray(z)
    for key in (1, 5, 8, 10, slice(None), slice(0, 11, 2), slice(4, 9)):
        _same(handle[key], z[key])


def test_never_written_array_reads_as_fill(tmp_path: Path) -> None:
    z = _zarr_array(tmp_path / "a", np.zeros((FRAMES, 3, 2), "uint16"), None, fill_value=3, write=False)
    handle = ZarrArray(z)
    _same(handle[4], z[4])
    _same(handle[:], np.full((FRAMES, 3, 2), 3, "uint16"))


@pytest.mark.parametrize("name", ["raw", "blosc-zstd-shuffle"])
def test_chunks_of_several_frames(tmp_path: Path, name: str) -> None:
    z = _zarr_array(tmp_path / "a", _frames((FRAMES, 6, 5), "uint16"), COMPRESSORS[name], chunk_frames=2)
    handle = ZarrArray(z)
    assert handle.direct
    for key in (0, 1, 9, 10, -1, slice(None), slice(1, 10, 3), slice(7, 11)):
        _same(handle[key], z[key])


def test_incompressible_blosc_chunks_read_without_decoding(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    noise = np.random.default_rng(1).integers(0, 256, (FRAMES, 64, 64, 3), dtype=np.uint8)
    z = _zarr_array(tmp_path / "a", noise, COMPRESSORS["blosc-lz4"])
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    offset, nbytes = _index(spec, 0)[0] or (0, 0)
    assert nbytes == noise[0].nbytes + zarr_chunks.BLOSC_HEADER
    out = np.empty((1, 64, 64, 3), np.uint8)
    assert isinstance(spec.codec.codec, zarr_chunks.BloscChunkCodec) and not spec.codec.checksum

    def no_decoding(*args: object) -> None:
        raise AssertionError("a plain copy was decoded")

    fd = os.open(spec.shard_path(0), os.O_RDONLY)
    try:
        with monkeypatch.context() as patched:
            patched.setattr(zarr_reads, "decode_chunk", no_decoding)
            zarr_reads._read_chunk(spec, fd, spec.shard_path(0), offset, nbytes, out)
    finally:
        os.close(fd)
    _same(out, noise[:1])
    _same(ZarrArray(z)[2:9], noise[2:9])


def test_other_keys_and_layouts_fall_back_to_zarr(tmp_path: Path) -> None:
    data = _frames((FRAMES, 6, 5), "uint16")
    z = _zarr_array(tmp_path / "a", data, COMPRESSORS["zstd"])
    handle = ZarrArray(z)
    for key in (11, -12, (Ellipsis, 1), (1, [0, 2]), [], [1, 11], [True, False], np.array([[0, 1]]),
                np.zeros(FRAMES, bool), slice(None, None, 0)):
        assert frame_selection(key, data.shape) is None
    _same(handle[[1, 11 - 1]], z[[1, 10]])
    with pytest.raises(IndexError):
        handle[[1, 11]]
    _same(handle[(Ellipsis, 1)], z[..., 1])
    with pytest.raises(IndexError):
        handle[11]
    unsharded = zarr.create_array(str(tmp_path / "b"), shape=data.shape, dtype=data.dtype, chunks=(1, 6, 5))
    unsharded[...] = data
    assert not ZarrArray(unsharded).direct
    _same(ZarrArray(unsharded)[3:5], data[3:5])
    split = zarr.create_array(str(tmp_path / "c"), shape=data.shape, dtype=data.dtype, chunks=(1, 3, 5),
                              shards=(SHARD, 6, 5))
    assert zarr_direct.shard_layout(split) is None
    memory = zarr.create_array(zarr.storage.MemoryStore(), shape=data.shape, dtype=data.dtype,
                               chunks=(1, 6, 5), shards=(SHARD, 6, 5))
    assert zarr_direct.shard_layout(memory) is None


def test_replaced_shard_file_is_read_afresh(tmp_path: Path) -> None:
    data = _frames((FRAMES, 6, 5), "uint16")
    z = _zarr_array(tmp_path / "a", data, COMPRESSORS["blosc-zstd-shuffle"])
    handle = ZarrArray(zarr.open_array(str(tmp_path / "a"), mode="r"))
    _same(handle[1], data[1])
    other = data[::-1].copy()
    z[0:SHARD] = other[0:SHARD]
    _same(handle[1], other[1])
    _same(handle[0:3], other[0:3])


def test_damaged_index_is_reported(tmp_path: Path) -> None:
    z = _zarr_array(tmp_path / "a", _frames((FRAMES, 6, 5), "uint16"), COMPRESSORS["zstd"])
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    path = spec.shard_path(1)
    raw = bytearray(Path(path).read_bytes())
    raw[-10] ^= 0xFF
    Path(path).write_bytes(bytes(raw))
    with pytest.raises(CorruptDataError, match=rf"shard {re.escape(path)} is damaged: the crc32c"):
        ZarrArray(z)[5]
    Path(path).write_bytes(b"short")
    with pytest.raises(CorruptDataError, match="shard index") as info:
        ZarrArray(z)[5]
    assert isinstance(info.value, LayoutError)  # a damaged store is a wrong layout too


@pytest.mark.parametrize("name", ["raw+crc32c", "blosc-lz4+crc32c", "zstd+crc32c"])
@pytest.mark.parametrize("incompressible", [True, False])
def test_damaged_chunk_is_reported(tmp_path: Path, name: str, incompressible: bool) -> None:
    """A flipped byte inside a checksummed chunk (read directly, or decoded) is an error naming
    the shard, where without the checksum a plain or lz4 chunk would read back wrong."""
    rng = np.random.default_rng(2)
    data = rng.integers(0, 256, (FRAMES, 16, 16, 3), dtype=np.uint8) if incompressible else _frames(
        (FRAMES, 16, 16, 3), "uint8")
    z = _zarr_array(tmp_path / "a", data, COMPRESSORS[name])
    spec = zarr_direct.shard_layout(z)
    assert spec is not None and spec.codec.checksum
    offset, nbytes = _index(spec, 0)[1] or (0, 0)
    raw = bytearray(Path(spec.shard_path(0)).read_bytes())
    raw[offset + nbytes // 2] ^= 0x10
    Path(spec.shard_path(0)).write_bytes(bytes(raw))
    zarr_direct.clear_index_cache()
    with pytest.raises(CorruptDataError, match=r"damaged: a chunk does not decode \(.*crc32c"):
        ZarrArray(z)[1]
    _same(ZarrArray(z)[0], data[0])  # the other chunks read as before
    with pytest.raises(ValueError, match="checksum"):  # plain zarr finds it too
        zarr.open_array(str(tmp_path / "a"), mode="r")[1]


def test_zstd_content_size() -> None:
    import numcodecs

    for n in (0, 1, 255, 256, 70_000, 5_000_000):
        frame = numcodecs.Zstd(level=1).encode(np.zeros(n, np.uint8))
        assert zarr_chunks.zstd_content_size(memoryview(frame)) == n
    with pytest.raises(ValueError, match="zstd"):
        zarr_chunks.zstd_content_size(memoryview(b"not a zstd frame"))


# --- writing --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(COMPRESSORS))
@pytest.mark.parametrize("chunk_frames", [1, 2])
def test_encoded_shards_read_back_by_plain_zarr(tmp_path: Path, name: str, chunk_frames: int) -> None:
    data = _frames((FRAMES, 6, 5), "uint16")
    data[6] = 0
    z = _zarr_array(tmp_path / "a", data, COMPRESSORS[name], chunk_frames=chunk_frames, write=False)
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    for shard in range(spec.num_shards):
        zarr_direct.write_shard(spec, shard, data[shard * SHARD:(shard + 1) * SHARD])
    reopened = zarr.open_array(str(tmp_path / "a"), mode="r")
    _same(reopened[...], data)
    _same(reopened[5], data[5])
    _same(reopened[9:11], data[9:11])
    _same(ZarrArray(reopened)[...], data)


def test_writer_of_a_trial_reads_back_identically(tmp_path: Path) -> None:
    arrays = robot_arrays(frames=2 * layout.SHARD_FRAMES + 5, height=12, width=16, seed=3)
    meta = robot_meta("t1", np.random.default_rng(0))
    url = tmp_path / "ds.zarr"
    with DatasetWriter.create(url, {"name": "direct"}) as writer:
        writer.add_trial(meta, arrays)
    root = url / layout.trial_path("t1")
    for name, expected in arrays.items():
        plain = zarr.open_array(str(root / name), mode="r")
        _same(plain[...], expected)
    with open_dataset(url) as ds:
        trial = ds.trials["t1"]
        for name, expected in arrays.items():
            handle = trial[name].handle
            assert isinstance(handle, ZarrArray)
            assert handle.direct == layout.TRIAL_ARRAYS[name].per_frame
            _same(trial[name][...], expected)
            _same(trial[name][-1], expected[-1])


def test_background_error_reaches_commit_and_abort_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = {"n": 0}
    lock = threading.Lock()
    real = zarr_direct.write_shard

    def failing(spec: zarr_direct.ShardLayout, shard: int, block: np.ndarray) -> None:
        with lock:
            calls["n"] += 1
            n = calls["n"]
        if n == 3:
            raise OSError("disk full (simulated)")
        real(spec, shard, block)

    monkeypatch.setattr("uwlpd.store.zarr_backend.write_shard", failing)
    arrays = robot_arrays(frames=4 * layout.SHARD_FRAMES, height=12, width=16)
    url = tmp_path / "ds.zarr"
    with DatasetWriter.create(url, {"name": "direct"}) as writer:
        with pytest.raises(WriteError, match="disk full"):
            writer.add_trial(robot_meta("t1", np.random.default_rng(0)), arrays)
        assert os.listdir(url / layout.TRIALS) == ["zarr.json"]
    with open_dataset(url) as ds:
        assert ds.trial_ids == []


def test_pool_reports_first_error_and_shutdown_drops_queued_work() -> None:
    pool = ShardPool(1)
    started = threading.Event()
    release = threading.Event()
    done: list[int] = []

    def slow() -> None:
        started.set()
        release.wait(5)
        done.append(1)

    def fail() -> None:
        raise ValueError("boom")

    pool.submit(slow)
    started.wait(5)
    pool.submit(lambda: done.append(2))
    release.set()
    pool.submit(fail)
    with pytest.raises(ValueError, match="boom"):
        pool.wait()
    assert done == [1, 2]
    release.clear()
    started.clear()
    pool.submit(slow)
    started.wait(5)
    pool.submit(lambda: done.append(3))
    threading.Timer(0.2, release.set).start()
    pool.shutdown()  # drops the queued task at once, then waits for the running one
    assert done == [1, 2, 1]


def test_unaligned_writes_go_through_zarr(tmp_path: Path) -> None:
    data = _frames((FRAMES, 6, 5), "uint16")
    z = _zarr_array(tmp_path / "a", data, COMPRESSORS["zstd"], write=False)
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    pool = ShardPool(2)
    target = ShardedArrayWriter(z, spec, pool)
    target[0:SHARD] = data[0:SHARD]
    target[SHARD:6] = data[SHARD:6]
    target[6:FRAMES] = data[6:FRAMES]
    target[2] = data[2]
    pool.wait()
    pool.shutdown()
    _same(zarr.open_array(str(tmp_path / "a"), mode="r")[...], data)


def test_incompressible_blosc_chunks_are_written_as_plain_copies(tmp_path: Path) -> None:
    noise = np.random.default_rng(2).integers(0, 256, (FRAMES, 32, 32, 3), dtype=np.uint8)
    noise[2] = 0  # compressible, but after a plain copy in the same shard: stored plain too
    noise[4] = 0  # the first chunk of shard 1 compresses; the rest of that shard is tried
    noise[8, :8] = 0  # shard 2 starts with a chunk that compresses by ~1.3x only: plain copies
    z = _zarr_array(tmp_path / "a", noise, COMPRESSORS["blosc-lz4"], write=False)
    spec = zarr_direct.shard_layout(z)
    assert spec is not None
    for shard in range(spec.num_shards):
        zarr_direct.write_shard(spec, shard, noise[shard * SHARD:(shard + 1) * SHARD])
    plain = noise[0].nbytes + zarr_chunks.BLOSC_HEADER
    sizes = [[span[1] if span else 0 for span in _index(spec, shard)] for shard in range(spec.num_shards)]
    assert sizes[0] == [plain] * SHARD
    assert sizes[1][0] < plain // 10 and sizes[1][1:] == [plain] * (SHARD - 1)
    assert sizes[2] == [plain] * (FRAMES - 2 * SHARD) + [0]
    assert 1.1 < _lz4_ratio(noise[8]) < zarr_chunks.PLAIN_BELOW_RATIO
    _same(zarr.open_array(str(tmp_path / "a"), mode="r")[...], noise)
    _same(ZarrArray(z)[...], noise)


def test_a_failed_shard_write_raises_in_commit(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from uwlpd.store.zarr_backend import ZarrBackend

    def failing(spec: zarr_direct.ShardLayout, shard: int, block: np.ndarray) -> None:
        raise OSError("disk full (simulated)")

    backend = ZarrBackend.create(str(tmp_path / "ds.zarr"), {})
    backend.set_group_attrs(layout.TRIALS, {})
    writer = backend.begin_group(layout.TRIALS, "t1", overwrite=False)
    spec = layout.TRIAL_ARRAYS["labels/valid"]
    target = writer.create_array(spec, (layout.SHARD_FRAMES, 4, 5), spec.default_attrs())
    assert isinstance(target, ShardedArrayWriter)
    monkeypatch.setattr("uwlpd.store.zarr_backend.write_shard", failing)
    target[0:layout.SHARD_FRAMES] = np.ones((layout.SHARD_FRAMES, 4, 5), np.uint8)  # queued, not raised
    with pytest.raises(OSError, match="disk full"):
        writer.commit({})
    writer.abort()
    assert os.listdir(tmp_path / "ds.zarr" / layout.TRIALS) == ["zarr.json"]
    assert backend.children(layout.TRIALS) == []
