"""``release publish`` to a local S3 server (moto) and to a directory; interrupted publishes."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import fsspec
import numpy as np
import pytest

import uwlpd
from uwlpd.errors import IncompleteReleaseError, PublishError, ReleaseExistsError
from uwlpd.progress import Progress
from uwlpd.release import diff_releases, publish_release, read_manifest, split_trial_ids, verify_release
from uwlpd.release.manifest import MANIFEST_NAME


def test_publish_to_s3_and_read_back(release: Path, bucket: str) -> None:
    url = f"{bucket}/uwlpd/1.0.0"
    report = publish_release(release, url)
    assert report.ok and report.checked == len(read_manifest(release).files)
    assert verify_release(url).ok
    local = release / "dataset.zarr"
    with uwlpd.open_dataset(f"{url}/dataset.zarr") as remote, uwlpd.open_dataset(local) as ds:
        assert remote.trial_ids == ds.trial_ids and remote.info.version == "1.0.0"
        liquid = remote.trials["r1"].labels.liquid[2:5]
        np.testing.assert_array_equal(liquid, ds.trials["r1"].labels.liquid[2:5])
    assert split_trial_ids(f"{url}/dataset.zarr", "test") == ["r0"]
    assert diff_releases(release, url).same_content


def test_interrupted_publish_leaves_no_manifest(
    release: Path, bucket: str, fail_after: Callable[[int], Progress],
) -> None:
    url = f"{bucket}/half"
    with pytest.raises(PublishError, match=r"injected failure.*stays invisible"):
        publish_release(release, url, workers=2, progress=fail_after(5))
    fs = fsspec.filesystem("s3")
    fs.invalidate_cache()
    uploaded = fs.find(url)
    assert 5 <= len(uploaded) < len(read_manifest(release).files)
    assert not fs.exists(f"{url}/{MANIFEST_NAME}")
    report = verify_release(url)
    assert report.incomplete and "incomplete" in report.problems()[0]
    with pytest.raises(IncompleteReleaseError):
        read_manifest(url)
    assert publish_release(release, url).ok  # publishing again completes it
    assert verify_release(url).ok


def test_published_release_is_immutable(release: Path, bucket: str) -> None:
    url = f"{bucket}/once"
    publish_release(release, url)
    with pytest.raises(ReleaseExistsError, match="already holds a published release"):
        publish_release(release, url)


def test_publish_to_a_directory(tmp_path: Path, release: Path) -> None:
    target = tmp_path / "mirror" / "1.0.0"
    publish_release(release, str(target))
    assert verify_release(target).ok
    (target / "dataset.zarr/trials/r0/zarr.json").write_text("{}")
    assert list(verify_release(target).changed) == ["dataset.zarr/trials/r0/zarr.json"]


def test_foreign_files_at_target_are_refused(tmp_path: Path, release: Path) -> None:
    target = tmp_path / "busy"
    target.mkdir()
    (target / "other.txt").write_text("not ours")
    with pytest.raises(ReleaseExistsError, match=r"other\.txt"):
        publish_release(release, str(target))


def test_damaged_local_release_is_not_published(tmp_path: Path, release: Path) -> None:
    (release / "trials.csv").write_text("changed")
    with pytest.raises(uwlpd.UwlpdError, match=r"trials\.csv"):
        publish_release(release, str(tmp_path / "t"))
    assert not (tmp_path / "t").exists()
