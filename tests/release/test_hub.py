"""Hub-ready releases: the card's configs load with ``datasets`` exactly as the Parquet tables and
the catalog/frame table they come from; Croissant types and record sets read with ``mlcroissant``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

import uwlpd
from uwlpd.release import build_release, split_trial_ids, store_url

from .conftest import SPLITS

pq = pytest.importorskip("pyarrow.parquet")


def _front_matter(release: Path) -> dict[str, Any]:
    text = (release / "README.md").read_text()
    assert text.startswith("---\n")
    data: dict[str, Any] = yaml.safe_load(text.split("---\n")[1])
    return data


def _truth(release: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[dict[str, Any]]]:
    """Trial rows, frame rows and split rows worked out from the release's store and manifest."""
    with uwlpd.open_dataset(store_url(release)) as ds:
        trials = ds.catalog.to_arrow().to_pylist()
        frames = ds.frames.all().to_rows()
    members = [{"split": name, "trial_id": t} for name in sorted(SPLITS) for t in split_trial_ids(release, name)]
    return trials, frames, members


def test_parquet_tables_hold_the_catalog_frames_and_splits(release: Path) -> None:
    trials, frames, members = _truth(release)
    assert pq.read_table(release / "trials.parquet").to_pylist() == trials
    assert pq.read_table(release / "frames.parquet").to_pylist() == frames
    assert pq.read_table(release / "splits.parquet").to_pylist() == members
    assert members == [{"split": "test", "trial_id": "r0"}, {"split": "train", "trial_id": "r1"},
                       {"split": "train", "trial_id": "r2"}]
    assert (release / "trials.csv").is_file()


def test_card_metadata(release: Path) -> None:
    meta = _front_matter(release)
    assert meta["task_categories"] == ["image-segmentation"]
    with uwlpd.open_dataset(store_url(release)) as ds:
        assert 0 < len(ds.frames) < 1_000
    assert meta["size_categories"] == ["n<1K"]
    assert meta["license"] == "cc-by-4.0" and "thermal" in meta["tags"]
    configs = {c["config_name"]: c for c in meta["configs"]}
    assert list(configs) == ["trials", "frames", "splits"] and configs["trials"]["default"] is True
    assert configs["frames"]["data_files"] == [{"split": "full", "path": "frames.parquet"}]


@pytest.mark.parametrize(("frames", "category"), [
    (0, "n<1K"), (999, "n<1K"), (1_000, "1K<n<10K"), (9_999, "1K<n<10K"), (10_000, "10K<n<100K"),
    (454_050, "100K<n<1M"), (4_554_900 + 1_009 * 450, "1M<n<10M"), (10**9, "n>1B"),
])
def test_size_category(frames: int, category: str) -> None:
    from uwlpd.release.card import size_category

    assert size_category(frames) == category


def test_load_dataset_gives_exactly_the_tables(release: Path, hf: Any, tmp_path: Path) -> None:
    trials, frames, members = _truth(release)
    cache = str(tmp_path / "hf-cache")
    assert hf.get_dataset_config_names(str(release)) == ["trials", "frames", "splits"]
    expected = {"trials": trials, "frames": frames, "splits": members}
    for config, rows in expected.items():
        loaded = hf.load_dataset(str(release), config, cache_dir=cache)
        assert list(loaded) == ["full"], config
        assert loaded["full"].column_names == list(rows[0]), config
        assert loaded["full"].to_list() == rows, config
    default = hf.load_dataset(str(release), cache_dir=cache)
    assert list(default) == ["full"] and default["full"].to_list() == trials
    features = hf.load_dataset(str(release), "frames", split="full", cache_dir=cache).features
    assert (features["liquid_px"].dtype, features["onset"].dtype, features["trial_id"].dtype) == (
        "int64", "bool", "string")


def test_a_release_without_splits_has_no_splits_config(tmp_path: Path, dataset: Path, hf: Any) -> None:
    out = tmp_path / "nosplits"
    build_release(dataset, out, "1.0.0")
    assert pq.read_table(out / "splits.parquet").num_rows == 0
    assert [c["config_name"] for c in _front_matter(out)["configs"]] == ["trials", "frames"]
    assert hf.get_dataset_config_names(str(out)) == ["trials", "frames"]
    with uwlpd.open_dataset(store_url(out)) as ds:
        n_frames = len(ds.frames)
    loaded = hf.load_dataset(str(out), "frames", split="full", cache_dir=str(tmp_path / "hf-cache"))
    assert loaded.num_rows == n_frames


def test_croissant_types_numbers_as_numbers(release: Path) -> None:
    doc = json.loads((release / "croissant.json").read_text())
    sets = {r["@id"]: r for r in doc["recordSet"]}
    assert list(sets) == ["trials", "frames", "splits", "split_trials"]
    trial_types = {f["name"]: f["dataType"] for f in sets["trials"]["field"]}
    with uwlpd.open_dataset(store_url(release)) as ds:
        types = ds.catalog.types
    expected = {"bool": "sc:Boolean", "int": "sc:Integer", "float": "sc:Float", "str": "sc:Text"}
    assert trial_types == {name: expected[kind] for name, kind in types.items()}
    assert (trial_types["onset_frame"], trial_types["near_m"], trial_types["synthetic"]) == (
        "sc:Integer", "sc:Float", "sc:Boolean")
    frame_types = {f["name"]: f["dataType"] for f in sets["frames"]["field"]}
    assert frame_types["liquid_px"] == "sc:Integer" and frame_types["dropped_before"] == "sc:Boolean"
    files = {d["@id"]: d for d in doc["distribution"]}
    assert {"trials.parquet", "frames.parquet", "splits.parquet"} <= set(files)


def _decoded(record: dict[str, Any], prefix: str) -> dict[str, Any]:
    return {k.removeprefix(prefix): v.decode() if isinstance(v, bytes) else v for k, v in record.items()}


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_mlcroissant_iterates_frames_and_split_trials(release: Path) -> None:
    mlc = pytest.importorskip("mlcroissant")
    _, frames, members = _truth(release)
    dataset = mlc.Dataset(str(release / "croissant.json"))
    assert [_decoded(r, "frames/") for r in dataset.records("frames")] == frames
    assert [_decoded(r, "split_trials/") for r in dataset.records("split_trials")] == members
    with uwlpd.open_dataset(store_url(release)) as ds:
        fills = {r["trial_id"]: r.get("fill") for r in ds.catalog.rows}
    read = {r["trial_id"]: r["fill"] for r in (_decoded(x, "trials/") for x in dataset.records("trials"))}
    assert read == fills and isinstance(read["r0"], int)
