"""Path rules: symbolic links refused by build, verify and publish; no path leaves the release."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from uwlpd.errors import ManifestError, ReleasePathError
from uwlpd.release import build_release, publish_release, read_manifest, store_url, verify_release
from uwlpd.release.manifest import MANIFEST_NAME
from uwlpd.release.paths import check_regular_file, relpath_problem


@pytest.mark.parametrize(("relpath", "problem"), [
    ("dataset.zarr/zarr.json", None),
    ("README.md", None),
    ("../other.zarr", "'..' leaves the release"),
    ("dataset.zarr/../../x", "'..' leaves the release"),
    ("/etc/passwd", "absolute paths are not allowed"),
    ("C:/x", "absolute paths are not allowed"),
    ("a//b", "empty and '.' components are not allowed"),
    ("./a", "empty and '.' components are not allowed"),
    ("a\\b", "backslashes and NUL are not allowed"),
    ("", "empty path"),
])
def test_relpath_rules(relpath: str, problem: str | None) -> None:
    assert relpath_problem(relpath) == problem


def _secret(tmp_path: Path) -> Path:
    secret = tmp_path / "secret.txt"
    secret.write_text("outside the release\n")
    return secret


def test_build_refuses_a_link_in_the_dataset(tmp_path: Path, dataset: Path) -> None:
    os.symlink(_secret(tmp_path), dataset / "trials" / "r0" / "notes.txt")
    with pytest.raises(ReleasePathError, match=r"trials/r0/notes\.txt: symbolic link"):
        build_release(dataset, tmp_path / "out", "1.0.0")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr", "secret.txt"]


def test_build_refuses_a_linked_directory(tmp_path: Path, dataset: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(dataset / "trials" / "r2", elsewhere)
    shutil.rmtree(dataset / "trials" / "r2")
    os.symlink(elsewhere, dataset / "trials" / "r2")
    with pytest.raises(ReleasePathError, match=r"trials/r2: symbolic link"):
        build_release(dataset, tmp_path / "out", "1.0.0")
    assert not (tmp_path / "out").exists()


def test_verify_reports_links_and_never_reads_them(tmp_path: Path, release: Path) -> None:
    target = release / "trials.csv"
    saved = tmp_path / "trials.csv"
    shutil.copy(target, saved)
    target.unlink()
    os.symlink(saved, target)  # same bytes, but through a link
    os.symlink(_secret(tmp_path), release / "dataset.zarr" / "extra.txt")
    report = verify_release(release)
    assert not report.ok
    assert report.unsafe == {"trials.csv": "symbolic link, never followed",
                             "dataset.zarr/extra.txt": "symbolic link, never followed"}
    assert report.missing == [] and report.extra == [] and report.changed == {}
    assert "unsafe: trials.csv (symbolic link, never followed)" in report.problems()


def test_verify_refuses_a_linked_manifest(tmp_path: Path, release: Path) -> None:
    saved = tmp_path / MANIFEST_NAME
    shutil.move(release / MANIFEST_NAME, saved)
    os.symlink(saved, release / MANIFEST_NAME)
    with pytest.raises(ReleasePathError, match=r"manifest\.json: symbolic link"):
        verify_release(release)


def test_publish_refuses_a_link_and_uploads_nothing(tmp_path: Path, release: Path) -> None:
    target = release / "README.md"
    content = target.read_bytes()
    target.unlink()
    secret = tmp_path / "README-elsewhere.md"
    secret.write_bytes(content)  # same size and hash as the manifest says: only the link is wrong
    os.symlink(secret, target)
    with pytest.raises(ReleasePathError, match=r"README\.md: symbolic link"):
        publish_release(release, str(tmp_path / "pub"))
    assert not (tmp_path / "pub").exists()


def test_each_upload_is_checked_for_links(tmp_path: Path, release: Path) -> None:
    """What publish checks just before each upload, in case a link appeared after the listing."""
    secret = _secret(tmp_path)
    with pytest.raises(ReleasePathError, match=r"'\.\.' leaves the release"):
        check_regular_file(str(release), "trials.csv/../../secret.txt")
    os.symlink(secret, release / "link")
    with pytest.raises(ReleasePathError, match=r"link: symbolic link"):
        check_regular_file(str(release), "link")
    os.symlink(release / "dataset.zarr", release / "dir-link")
    with pytest.raises(ReleasePathError, match=r"dir-link: symbolic link"):
        check_regular_file(str(release), "dir-link/zarr.json")
    assert check_regular_file(str(release), "dataset.zarr/zarr.json").endswith("dataset.zarr/zarr.json")


def _edit_manifest(release: Path, **changes: object) -> None:
    data = json.loads((release / MANIFEST_NAME).read_text())
    data.update(changes)
    (release / MANIFEST_NAME).write_text(json.dumps(data))


def test_store_outside_the_release_is_refused(tmp_path: Path, release: Path) -> None:
    other = tmp_path / "other.zarr"
    shutil.copytree(release / "dataset.zarr", other)
    _edit_manifest(release, store="../other.zarr")
    with pytest.raises(ManifestError, match=r"store: '\.\./other\.zarr' must be a relative path inside the release"):
        read_manifest(release)
    _edit_manifest(release, store="/" + str(other).lstrip("/"))
    with pytest.raises(ManifestError, match=r"store: .*absolute paths are not allowed"):
        store_url(release)


def test_store_linked_outside_the_release_is_refused(tmp_path: Path, release: Path) -> None:
    other = tmp_path / "other.zarr"
    shutil.move(release / "dataset.zarr", other)
    os.symlink(other, release / "dataset.zarr")
    with pytest.raises(ReleasePathError, match=r"resolves to .*other\.zarr, outside the release"):
        store_url(release)


def test_file_paths_outside_the_release_are_refused(release: Path) -> None:
    data = json.loads((release / MANIFEST_NAME).read_text())
    data["files"]["../../etc/passwd"] = {"sha256": "0" * 64, "size": 1}
    (release / MANIFEST_NAME).write_text(json.dumps(data))
    with pytest.raises(ManifestError, match=r"files: file '\.\./\.\./etc/passwd' must be a relative path"):
        verify_release(release)
    with pytest.raises(ManifestError, match="files: file"):
        publish_release(release, str(release.parent / "pub"))
    assert not (release.parent / "pub").exists()


@pytest.mark.filterwarnings("ignore:Object at .* is not recognized:UserWarning")
def test_staging_leftovers_are_never_released(tmp_path: Path, dataset: Path) -> None:
    (dataset / "trials" / "zarr.0123abcd.partial").write_text("{}")  # zarr's interrupted zarr.json write
    (dataset / "trials" / "r0" / "zarr.feed.partial").write_text("{}")
    half = dataset / "trials" / ".partial-r9-0a1b2c3d4e5f"
    shutil.copytree(dataset / "trials" / "r1", half)
    manifest = build_release(dataset, tmp_path / "out", "1.0.0")
    listed = set(manifest.files)
    assert not [p for p in listed if ".partial" in p or "/." in p]
    on_disk = {p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*") if p.is_file()}
    assert on_disk == listed | {MANIFEST_NAME}
    assert sorted(manifest.trials) == ["r0", "r1", "r2", "s0"]
