"""Staging of release writes: one writer per output, stale staging removed, no leftover."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import fsspec
import pytest

from uwlpd.errors import PublishError, ReleaseBusyError
from uwlpd.progress import Progress
from uwlpd.release import build_release, publish_release, read_manifest, verify_release
from uwlpd.release.manifest import MANIFEST_NAME
from uwlpd.release.staging import output_lock, staging_path, stale_staging, write_atomic


def _tree(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


def test_output_lock_is_exclusive_and_leaves_nothing(tmp_path: Path) -> None:
    out = tmp_path / "rel"
    with output_lock(out, "built"):
        assert _tree(tmp_path) == [".rel.lock"]
        busy = rf"{out} is being built by pid {os.getpid()} on .* since 20"
        with pytest.raises(ReleaseBusyError, match=busy), output_lock(out, "built"):
            pass
    assert _tree(tmp_path) == []


def test_build_refuses_while_locked(tmp_path: Path, dataset: Path) -> None:
    out = tmp_path / "rel"
    with output_lock(out, "published"), pytest.raises(ReleaseBusyError, match="is being published by pid"):
        build_release(dataset, out, "1.0.0")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr"]


def test_rebuild_removes_stale_staging(tmp_path: Path, dataset: Path) -> None:
    out = tmp_path / "rel"
    stale = staging_path(out)
    shutil.copytree(dataset, stale / "dataset.zarr")  # what a killed build leaves
    (tmp_path / f".{out.name}.lock").write_text("pid 1 on gone since 2020")  # an unheld lock file
    assert stale_staging(out) == [stale]
    build_release(dataset, out, "1.0.0")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr", "rel"]
    assert verify_release(out).ok


def test_write_atomic(tmp_path: Path) -> None:
    target = tmp_path / "f.json"
    write_atomic(target, b"one")
    write_atomic(target, b"two")
    assert target.read_bytes() == b"two" and _tree(tmp_path) == ["f.json"]


def test_interrupted_publish_to_memory_then_rerun(
    release: Path, fail_after: Callable[[int], Progress],
) -> None:
    url = "memory://uwlpd-staging/half"
    with pytest.raises(PublishError, match="stays invisible"):
        publish_release(release, url, workers=1, progress=fail_after(3))
    fs = fsspec.filesystem("memory")
    assert not fs.exists(f"{url}/{MANIFEST_NAME}")
    assert verify_release(url).incomplete
    assert publish_release(release, url).ok
    listed = sorted(p.removeprefix("/uwlpd-staging/half/") for p in fs.find(url))
    assert listed == sorted([*read_manifest(release).files, MANIFEST_NAME])
    report = verify_release(url)
    assert report.ok and report.digests_checked == 4


def test_publish_to_a_directory_removes_stale_staging(tmp_path: Path, release: Path) -> None:
    target = tmp_path / "pub"
    target.mkdir()
    stale = staging_path(target / MANIFEST_NAME)
    stale.write_text("{\"half\": ")  # a manifest write that was killed
    publish_release(release, str(target))
    assert _tree(target) == sorted({*_tree(release)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr", "pub", "v1.0.0"]
