"""Release progress: build, verify and publish count the manifest's bytes and the records."""

from __future__ import annotations

import itertools
from pathlib import Path

from uwlpd.progress import ProgressEvent
from uwlpd.release import build_release, publish_release, read_manifest, verify_release
from uwlpd.release.hashing import FileTree, hash_files

from ..progress_checks import completed_task


def _bytes(release: Path) -> int:
    return sum(entry.size for entry in read_manifest(release).files.values())


def test_build_counts_the_manifests_bytes(dataset: Path, tmp_path: Path) -> None:
    events: list[ProgressEvent] = []
    manifest = build_release(dataset, tmp_path / "rel", "1.0.0", workers=2, progress=events.append)
    total = sum(entry.size for entry in manifest.files.values())
    assert total == sum(p.stat().st_size for p in (tmp_path / "rel").rglob("*")
                        if p.is_file() and p.name != "manifest.json")
    digests = completed_task(events, "digests", 4, "record")
    assert [e.item for e in digests[1:]] == ["trial r0", "trial r1", "trial r2", "trial s0"]
    hashed = completed_task(events, "sha256", total, "B")
    assert sorted(e.item for e in hashed[1:]) == sorted(manifest.files)  # type: ignore[type-var]
    for before, after in itertools.pairwise(hashed):
        assert after.done - before.done == manifest.files[str(after.item)].size
    completed_task(events, "verify", total, "B")  # the finished release is re-read before it is moved in
    assert [e.task for e in events if e.item is None] == ["digests", "sha256", "verify"]


def test_verify_counts_the_manifests_bytes_and_records(release: Path) -> None:
    events: list[ProgressEvent] = []
    assert verify_release(release, workers=3, progress=events.append).ok
    completed_task(events, "verify", _bytes(release), "B")
    completed_task(events, "digests", 4, "record")
    assert [e.task for e in events if e.item is None] == ["verify", "digests"]


def test_publish_counts_the_upload_then_the_check(release: Path, tmp_path: Path) -> None:
    events: list[ProgressEvent] = []
    assert publish_release(release, str(tmp_path / "pub"), workers=2, progress=events.append).ok
    uploaded = completed_task(events, "upload", _bytes(release), "B")
    assert sorted(e.item for e in uploaded[1:]) == sorted(read_manifest(release).files)  # type: ignore[type-var]
    completed_task(events, "verify", _bytes(release), "B")


def test_hashing_without_sizes_learns_its_total_at_the_end(release: Path) -> None:
    events: list[ProgressEvent] = []
    names = sorted(read_manifest(release).files)
    hash_files(FileTree.at(release), names, progress=events.append, task="rehash")
    assert all(e.total is None for e in events[:-1])
    completed_task(events, "rehash", _bytes(release), "B")
