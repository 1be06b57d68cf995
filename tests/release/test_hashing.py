"""Streaming, parallel sha256 of files."""

from __future__ import annotations

import hashlib
import io
from pathlib import Path

import pytest

from uwlpd.release.hashing import FileTree, hash_files, hash_stream


@pytest.mark.parametrize("size", [0, 1, 4095, 4096, 4097, 3 * 4096 + 5])
def test_hash_stream_matches_hashlib_across_blocks(size: int) -> None:
    data = bytes(range(256)) * (size // 256 + 1)
    data = data[:size]
    entry = hash_stream(io.BytesIO(data), block_bytes=4096)
    assert (entry.sha256, entry.size) == (hashlib.sha256(data).hexdigest(), size)


def test_hash_files_in_parallel(tmp_path: Path) -> None:
    for i in range(12):
        (tmp_path / "d" / str(i % 3)).mkdir(parents=True, exist_ok=True)
        (tmp_path / "d" / str(i % 3) / f"f{i}").write_bytes(bytes([i]) * (1000 * i))
    tree = FileTree.at(tmp_path)
    sizes = tree.sizes()
    out = hash_files(tree, sizes, sizes=sizes, workers=3)
    assert list(out) == sorted(sizes)
    for path, entry in out.items():
        assert entry.sha256 == hashlib.sha256((tmp_path / path).read_bytes()).hexdigest()


def test_unreadable_file_is_reported(tmp_path: Path) -> None:
    seen: dict[str, str] = {}
    out = hash_files(FileTree.at(tmp_path), ["gone"],
                     on_error=lambda p, e: seen.update({p: type(e).__name__}))
    assert out == {} and seen == {"gone": "FileNotFoundError"}


def test_unreachable_storage_is_a_typed_error(s3_endpoint: str) -> None:
    from uwlpd.errors import ReleaseStorageError
    from uwlpd.release import verify_release

    closed_port = {"endpoint_url": "http://127.0.0.1:9", "config_kwargs": {"retries": {"max_attempts": 1}}}
    with pytest.raises(ReleaseStorageError, match=r"storage error while working on s3://nowhere/x"):
        verify_release("s3://nowhere/x", storage_options=closed_port)
