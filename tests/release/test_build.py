"""``release build``: layout, manifest, content version, splits, atomicity."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import uwlpd
from uwlpd.errors import ReleaseExistsError, SplitError
from uwlpd.release import build_release, read_manifest, release_splits, split_trial_ids, store_url
from uwlpd.release.digest import group_digest
from uwlpd.release.hashing import FileTree, hash_files
from uwlpd.release.manifest import MANIFEST_NAME
from uwlpd.store.layout import trial_path

from .conftest import SPLITS, robot, write_dataset


def test_release_layout_and_manifest(release: Path, dataset: Path) -> None:
    names = sorted(p.name for p in release.iterdir())
    assert names == ["README.md", "croissant.json", "dataset.zarr", "frames.parquet", "manifest.json",
                     "splits.parquet", "trials.csv", "trials.parquet"]
    manifest = read_manifest(release)
    assert (manifest.version, manifest.format_version, manifest.store) == ("1.0.0", "1.4", "dataset.zarr")
    assert manifest.uwlpd_version == uwlpd.__version__ and manifest.parent is None
    assert sorted(manifest.trials) == ["r0", "r1", "r2", "s0"]
    on_disk = {p.relative_to(release).as_posix() for p in release.rglob("*") if p.is_file()}
    assert set(manifest.files) == on_disk - {MANIFEST_NAME}
    rehashed = hash_files(FileTree.at(release), manifest.files)
    assert rehashed == manifest.files


def test_content_version_is_set_in_the_copy_only(release: Path, dataset: Path) -> None:
    with uwlpd.open_dataset(store_url(release)) as ds:
        assert ds.info.version == "1.0.0" and ds.catalog_is_current()
    with uwlpd.open_dataset(dataset) as ds:
        assert ds.info.version == "0.0.1"


def test_trial_digest_ignores_encoding(tmp_path: Path, release: Path, dataset: Path) -> None:
    h5 = tmp_path / "ds.h5"
    from uwlpd.store.convert import convert_dataset

    convert_dataset(str(dataset), str(h5))
    other = build_release(h5, tmp_path / "h5-release", "1.0.0", splits=SPLITS)
    assert other.store == "dataset.h5"
    assert {t: d.digest for t, d in other.trials.items()} == {
        t: d.digest for t, d in read_manifest(release).trials.items()
    }
    with uwlpd.open_dataset(release / "dataset.zarr") as ds:
        assert group_digest(ds.backend, trial_path("r0")) == read_manifest(release).trials["r0"]


def test_splits_are_stored_and_resolved(release: Path) -> None:
    assert release_splits(release) == SPLITS
    manifest = read_manifest(release)
    assert (manifest.splits["test"].trials, manifest.splits["train"].trials) == (1, 2)
    assert split_trial_ids(release, "test") == ["r0"]
    assert split_trial_ids(release / "dataset.zarr", "train") == ["r1", "r2"]
    with uwlpd.open_dataset(release / "dataset.zarr") as ds:
        assert split_trial_ids(ds, "test") == ["r0"]
    with pytest.raises(SplitError, match=r"no split 'val'.*test, train"):
        split_trial_ids(release, "val")


def test_card_and_table(release: Path) -> None:
    card = (release / "README.md").read_text()
    for text in ("# uwlpd-test 1.0.0", "| collection | new: 2, test: 1 |", '`collection == "test"`',
                 "split_trial_ids", "Schenck & Fox 2017", "| threshold | 0.6 |", "Limitations", "CC-BY-4.0"):
        assert text in card
    lines = (release / "trials.csv").read_text().splitlines()
    assert lines[0].startswith("trial_id,") and len(lines) == 5


def test_bad_split_leaves_nothing(tmp_path: Path, dataset: Path) -> None:
    out = tmp_path / "bad"
    with pytest.raises(SplitError, match=r"split 'oops'.*colour"):
        build_release(dataset, out, "1.0.0", splits={"oops": 'colour == "red"'})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr"]


def test_existing_output_is_refused(release: Path, dataset: Path) -> None:
    before = json.loads((release / MANIFEST_NAME).read_text())
    with pytest.raises(ReleaseExistsError, match="already exists"):
        build_release(dataset, release, "1.0.1")
    assert json.loads((release / MANIFEST_NAME).read_text()) == before


def test_the_card_says_which_robot_trials_are_synthetic(tmp_path: Path) -> None:
    real = [robot("r0", 0), robot("r1", 1)]
    synthetic = [({**m, "trial_id": f"s{i}", "synthetic": True}, a) for i, (m, a) in enumerate(real)]
    cases = {"real": real, "synthetic": synthetic, "mixed": [real[0], synthetic[1]]}
    cards = {}
    for name, trials in cases.items():
        write_dataset(tmp_path / f"{name}.zarr", trials)
        build_release(tmp_path / f"{name}.zarr", tmp_path / name, "1.0.0")
        cards[name] = (tmp_path / name / "README.md").read_text()
        collection = json.loads((tmp_path / name / "croissant.json").read_text())["rai:dataCollection"]
        assert collection in cards[name]
    assert "Real robot trials" in cards["real"] and "Synthetic robot trials" not in cards["real"]
    assert "Synthetic robot trials" in cards["synthetic"] and "Real robot trials" not in cards["synthetic"]
    assert "heated water" not in cards["synthetic"]
    assert "1 of the 2 robot trials are real and 1 synthetic" in cards["mixed"]
    assert "Simulated sequences" not in cards["real"]  # no sim trials in these releases


def test_release_frame_table(release: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    with uwlpd.open_dataset(release / "dataset.zarr") as ds:
        expected = ds.frames.all().to_rows()
    assert expected and pq.read_table(release / "frames.parquet").to_pylist() == expected
    assert "frames.parquet" in read_manifest(release).files
