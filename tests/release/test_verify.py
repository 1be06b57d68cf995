"""``release verify``: every damaged, missing or extra file is named; incomplete releases."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from uwlpd.errors import IncompleteReleaseError, ReleaseNotFoundError
from uwlpd.release import verify_release
from uwlpd.release.manifest import MANIFEST_NAME


def _shard(release: Path) -> str:
    shards = sorted(p for p in (release / "dataset.zarr/trials/r1/color").rglob("*") if p.is_file()
                    and p.name != "zarr.json")
    return shards[0].relative_to(release).as_posix()


def test_intact_release_is_ok(release: Path) -> None:
    report = verify_release(release)
    assert report.ok and report.version == "1.0.0" and report.checked > 20 and report.problems() == []


def test_flipped_byte_is_named(release: Path) -> None:
    path = _shard(release)
    data = bytearray((release / path).read_bytes())
    data[len(data) // 2] ^= 0x01
    (release / path).write_bytes(bytes(data))
    report = verify_release(release)
    assert not report.ok and report.changed == {path: "sha256 differs from the manifest"}
    assert report.problems() == [f"changed: {path} (sha256 differs from the manifest)"]


def test_truncated_chunk_is_named(release: Path) -> None:
    path = _shard(release)
    data = (release / path).read_bytes()
    (release / path).write_bytes(data[:-7])
    report = verify_release(release)
    assert list(report.changed) == [path] and "size" in report.changed[path]
    assert not report.missing and not report.extra


def test_deleted_file_is_named(release: Path) -> None:
    (release / "dataset.zarr/trials/r2/zarr.json").unlink()
    report = verify_release(release)
    assert report.missing == ["dataset.zarr/trials/r2/zarr.json"] and not report.changed


def test_added_file_is_named(release: Path) -> None:
    (release / "dataset.zarr/trials/r0/notes.txt").write_text("hello")
    report = verify_release(release)
    assert report.extra == ["dataset.zarr/trials/r0/notes.txt"] and not report.missing


def test_no_manifest_is_incomplete(release: Path) -> None:
    (release / MANIFEST_NAME).unlink()
    report = verify_release(release)
    assert report.incomplete and not report.ok and "incomplete" in report.problems()[0]
    with pytest.raises(IncompleteReleaseError, match="incomplete"):
        report.raise_for_problems()


def test_missing_release(tmp_path: Path) -> None:
    with pytest.raises(ReleaseNotFoundError, match="no release at"):
        verify_release(tmp_path / "nowhere")


def test_copied_release_verifies(tmp_path: Path, release: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(release, copy)
    assert verify_release(copy).ok


def test_digests_are_recomputed(release: Path) -> None:
    report = verify_release(release)
    assert report.digests_checked == 4 and report.digests_skipped is None and report.records == {}


def test_manifest_digest_that_does_not_match_the_data(release: Path) -> None:
    data = json.loads((release / MANIFEST_NAME).read_text())
    data["trials"]["r1"]["arrays"]["labels/liquid"] = "0" * 64
    data["trials"]["r1"]["digest"] = "1" * 64
    (release / MANIFEST_NAME).write_text(json.dumps(data))
    report = verify_release(release)
    assert report.changed == {} and report.checked > 20  # every file still matches its hash
    assert report.records == {"trial r1": "differs from the manifest: arrays labels/liquid"}
    assert report.problems() == ["digest: trial r1 (differs from the manifest: arrays labels/liquid)"]
    assert verify_release(release, digests=False).ok


def test_trial_missing_from_the_manifest_digests(release: Path) -> None:
    data = json.loads((release / MANIFEST_NAME).read_text())
    del data["trials"]["r2"]
    data["trials"]["r9"] = data["trials"]["r0"]
    (release / MANIFEST_NAME).write_text(json.dumps(data))
    report = verify_release(release)
    assert report.records == {"trial r2": "in the store, not in the manifest",
                              "trial r9": "in the manifest, not in the store"}


def test_digests_are_skipped_when_files_differ(release: Path) -> None:
    (release / "trials.csv").write_text("x")
    report = verify_release(release)
    assert report.digests_skipped == "the files do not match the manifest" and report.digests_checked == 0
