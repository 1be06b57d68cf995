"""``release diff`` at trial level and the semver rules of ``release build --parent``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import uwlpd
from uwlpd.errors import VersionBumpError
from uwlpd.release import build_release, diff_releases, read_manifest, release_splits
from uwlpd.release.diff import attribute_changes, bump_kind

from .conftest import robot


def _relabel(dataset: Path, trial_id: str, threshold: float) -> None:
    """Rewrite a trial with other liquid labels, as a run with another threshold would."""
    with uwlpd.open_dataset(dataset) as ds:
        trial = ds.trials[trial_id]
        meta: dict[str, Any] = dict(trial.attrs)
        meta.pop("complete")
        meta["provenance"] = {**meta["provenance"], "groundtruth": {**meta["provenance"]["groundtruth"],
                                                                     "threshold": threshold}}
        arrays = {name: np.asarray(array) for name, array in trial.arrays.items()}
        arrays["labels/liquid"] = np.zeros_like(arrays["labels/liquid"])
    with uwlpd.DatasetWriter.open(dataset) as writer:
        writer.add_trial(meta, arrays, overwrite=True)


def _fix_motion(dataset: Path, trial_id: str, motion: str) -> None:
    with uwlpd.open_dataset(dataset) as ds:
        trial = ds.trials[trial_id]
        meta: dict[str, Any] = {k: v for k, v in trial.attrs.items() if k != "complete"}
        meta["variables"] = {**meta["variables"], "motion": motion}
        arrays = {name: np.asarray(a) for name, a in trial.arrays.items()}
    with uwlpd.DatasetWriter.open(dataset) as writer:
        writer.add_trial(meta, arrays, overwrite=True)


def _add(dataset: Path, trial_id: str) -> None:
    with uwlpd.DatasetWriter.open(dataset) as ds:
        ds.add_trial(*robot(trial_id, 9, collection="new"))


def test_diff_names_added_relabelled_and_fixed_trials(tmp_path: Path, dataset: Path, release: Path) -> None:
    _add(dataset, "r3")
    _relabel(dataset, "r1", threshold=0.5)
    old_motion = robot("r2", 2)[0]["variables"]["motion"]
    _fix_motion(dataset, "r2", "minimal" if old_motion != "minimal" else "moderate")
    v2 = tmp_path / "v2.0.0"
    build_release(dataset, v2, "2.0.0", parent=release)
    result = diff_releases(release, v2)
    assert (result.a_version, result.b_version) == ("1.0.0", "2.0.0")
    assert result.added == ["r3"] and result.removed == [] and result.unchanged == 2
    assert set(result.changed) == {"r1", "r2"}
    assert result.changed["r1"].arrays == {"cache/frame_index": "changed", "labels/liquid": "changed"}
    assert result.changed["r1"].attributes == {"provenance.groundtruth.threshold": "changed"}
    assert result.changed["r2"].arrays == {}
    assert result.changed["r2"].attributes == {"variables.motion": "changed"}
    changed = "~ r1: arrays cache/frame_index, labels/liquid; attributes provenance.groundtruth.threshold"
    assert changed in result.lines()
    assert result.lines() == [  # the example of docs/releases.md, "Diffing"
        "1.0.0 -> 2.0.0: 1 added, 0 removed, 2 changed, 2 unchanged trials", "+ r3", changed,
        "~ r2: attributes variables.motion"]
    manifest = read_manifest(v2)
    assert manifest.parent is not None and manifest.parent.version == "1.0.0"
    assert {n: s.query for n, s in manifest.splits.items()} == release_splits(release)  # from the parent
    assert manifest.splits["train"].trials == 3
    assert "~ r2: attributes variables.motion" in (v2 / "README.md").read_text()


def test_changed_trials_need_a_major_bump(tmp_path: Path, dataset: Path, release: Path) -> None:
    _relabel(dataset, "r1", threshold=0.5)
    for version in ("1.1.0", "1.0.1"):
        expected = (r"trial r1 changed \(arrays cache/frame_index, labels/liquid; "
                    r"attributes provenance\.groundtruth\.threshold\).*2\.0\.0")
        with pytest.raises(VersionBumpError, match=expected):
            build_release(dataset, tmp_path / version, version, parent=release)
        assert not (tmp_path / version).exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_added_trials_need_a_minor_bump(tmp_path: Path, dataset: Path, release: Path) -> None:
    _add(dataset, "r3")
    with pytest.raises(VersionBumpError, match=r"patch.*adds trial r3.*1\.1\.0"):
        build_release(dataset, tmp_path / "p", "1.0.1", parent=release)
    manifest = build_release(dataset, tmp_path / "m", "1.1.0", parent=release)
    assert sorted(manifest.trials) == ["r0", "r1", "r2", "r3", "s0"]


def test_removed_trials_need_a_major_bump(tmp_path: Path, dataset: Path, release: Path) -> None:
    with uwlpd.DatasetWriter.open(dataset) as ds:
        ds.delete_trial("r2")
    with pytest.raises(VersionBumpError, match="trial r2 removed"):
        build_release(dataset, tmp_path / "m", "1.1.0", parent=release)


def test_patch_may_reencode(tmp_path: Path, dataset: Path, release: Path) -> None:
    from uwlpd.store.convert import convert_dataset

    convert_dataset(str(dataset), str(tmp_path / "ds.h5"))
    manifest = build_release(tmp_path / "ds.h5", tmp_path / "p", "1.0.1", parent=release)
    assert manifest.store == "dataset.h5"
    assert diff_releases(release, tmp_path / "p").same_content


def test_version_must_grow(tmp_path: Path, dataset: Path, release: Path) -> None:
    with pytest.raises(VersionBumpError, match="must be greater"):
        build_release(dataset, tmp_path / "same", "1.0.0", parent=release)


@pytest.mark.parametrize(("old", "new", "kind"), [
    ("1.0.0", "2.0.0", "major"), ("1.0.0", "1.1.0", "minor"), ("1.0.0", "1.0.1", "patch"),
    ("1.9.9", "2.0.0", "major"), ("2.0.0-rc.1", "2.0.0", "patch"), ("1.0.0-rc.2", "1.0.0-rc.10", "patch"),
])
def test_bump_kind(old: str, new: str, kind: str) -> None:
    assert bump_kind(old, new) == kind


def test_attribute_changes_paths() -> None:
    a = {"variables": {"motion": "high"}, "near_m": None, "complete": True, "inputs": [1]}
    b = {"variables": {"motion": "high", "fill": 30}, "near_m": 0.4, "complete": False, "inputs": [2]}
    assert attribute_changes(a, b) == {"variables.fill": "added", "near_m": "changed", "inputs": "changed"}
