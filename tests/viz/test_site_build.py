"""Building the dataset browser: pages and data, incremental and parallel builds, atomic output, errors."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import uwlpd
from uwlpd.cli.main import cli
from uwlpd.errors import QueryError, SiteError, SiteExistsError
from uwlpd.progress import ProgressEvent
from uwlpd.viz.site import SiteParams, build_site
from uwlpd.viz.site import build as site_build
from uwlpd.viz.site.build import RECORD_NAME, read_record

from ..progress_checks import completed_task
from .site_data import CALIBRATION_ID, ROBOT, SIM_ID, TILE_WIDTH_PX, make_site_dataset, robot_trial

PARAMS = SiteParams(tile_width_px=TILE_WIDTH_PX)
ALL = sorted([*ROBOT, SIM_ID])


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    return make_site_dataset(tmp_path / "ds.zarr")


def files(site: Path) -> dict[str, tuple[int, int]]:
    """Relative path -> (inode, size) of every file of a site."""
    return {str(p.relative_to(site)): (p.stat().st_ino, p.stat().st_size) for p in site.rglob("*") if p.is_file()}


def page_data(site: Path, trial_id: str) -> dict[str, object]:
    text = (site / "trials" / f"{trial_id}.html").read_text()
    found = re.search(r'<script type="application/json" id="site-data">(.*?)</script>', text, re.S)
    assert found is not None
    return dict(json.loads(found.group(1)))


def test_site_layout_and_embedded_data(dataset: Path, tmp_path: Path) -> None:
    report = build_site(dataset, tmp_path / "site", params=PARAMS)
    site = report.output
    assert report.trials == ALL and report.built == ALL and report.reused == []
    assert report.calibrations == [CALIBRATION_ID]
    assert (site / "index.html").is_file() and (site / "calibrations" / f"{CALIBRATION_ID}.html").is_file()
    with uwlpd.open_dataset(dataset) as ds:
        for tid in ALL:
            data = page_data(site, tid)
            trial = ds.trials[tid]
            assert data["frames"] == len(trial)
            assert data["area_px"] == [int((trial.labels.liquid[i] > 0).sum()) for i in range(len(trial))]
            strips = -(-len(trial) // PARAMS.frames_per_strip)
            assert sorted(p.name for p in (site / "trials" / tid).glob("strip-*")) == \
                [f"strip-{i:03d}.webp" for i in range(strips)]
    views = [v["name"] for v in page_data(site, "r-cup-30")["views"]]  # type: ignore[union-attr, index]
    assert views == ["color + liquid", "depth", "thermal on color"]
    sim_views = [v["name"] for v in page_data(site, SIM_ID)["views"]]  # type: ignore[union-attr, index]
    assert sim_views == ["color + liquid", "all liquid", "objects on top"]
    # nothing outside the site is referenced: every src and href is relative, and stays inside it
    for page in site.rglob("*.html"):
        for ref in re.findall(r'(?:src|href)="([^"]+)"', page.read_text()):
            assert "://" not in ref and not ref.startswith("/"), (page, ref)
            assert (page.parent / ref.split("#")[0]).resolve().is_relative_to(site.resolve()), (page, ref)
            assert (page.parent / ref.split("#")[0]).exists(), (page, ref)
    record = json.loads((site / RECORD_NAME).read_text())
    assert sorted(record["trials"]) == ALL


def test_unchanged_trials_are_not_rebuilt(dataset: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    build_site(dataset, site, params=PARAMS)
    before = files(site)
    again = build_site(dataset, site, params=PARAMS)
    assert again.built == [] and again.reused == ALL
    after = files(site)
    assets = [p for p in before if p.startswith("trials/") and "/" in p[len("trials/"):]]
    assert assets and all(after[p] == before[p] for p in assets)  # the same files (hard links), not rewritten
    with uwlpd.DatasetWriter.open(dataset) as writer:  # one trial re-written with other labels
        meta, arrays = robot_trial("r-mug-60", 1)
        arrays["labels/liquid"] = np.zeros_like(arrays["labels/liquid"])
        writer.add_trial(meta, arrays, overwrite=True)
    events: list[ProgressEvent] = []
    third = build_site(dataset, site, params=PARAMS, progress=events.append)
    assert third.built == ["r-mug-60"] and third.reused == [t for t in ALL if t != "r-mug-60"]
    counted = completed_task(events, "site", len(ALL), "trial")
    assert sorted(e.item for e in counted[1:]) == sorted(ALL)  # type: ignore[type-var]
    assert [e.item for e in counted[1:] if not e.info["reused"]] == ["r-mug-60"]
    assert page_data(site, "r-mug-60")["area_px"] == [0] * ROBOT["r-mug-60"][2]
    bigger = build_site(dataset, site, params=SiteParams(tile_width_px=TILE_WIDTH_PX + 16))
    assert bigger.built == ALL  # other parameters: every trial's pictures change


def test_parallel_build_gives_the_same_site(dataset: Path, tmp_path: Path) -> None:
    one = build_site(dataset, tmp_path / "one", params=PARAMS, workers=1).output
    two = build_site(dataset, tmp_path / "two", params=PARAMS, workers=2).output
    names = sorted(str(p.relative_to(one)) for p in one.rglob("*") if p.is_file())
    assert names == sorted(str(p.relative_to(two)) for p in two.rglob("*") if p.is_file())
    assert all((one / n).read_bytes() == (two / n).read_bytes() for n in names)


def test_query_selects_trials(dataset: Path, tmp_path: Path) -> None:
    report = build_site(dataset, tmp_path / "site", query='source == "mug"', params=PARAMS)
    assert report.trials == ["r-mug-60", "r-mug-90"]
    assert sorted(p.stem for p in (tmp_path / "site" / "trials").glob("*.html")) == report.trials
    assert 'source == "mug"' in (tmp_path / "site" / "index.html").read_text().replace("&quot;", '"')
    with pytest.raises(SiteError, match="selects no trial"):
        build_site(dataset, tmp_path / "none", query="fill == 0 and fill == 30", params=PARAMS)
    with pytest.raises(QueryError):
        build_site(dataset, tmp_path / "bad", query="fill >>> 3", params=PARAMS)
    assert not (tmp_path / "none").exists() and not (tmp_path / "bad").exists()


def test_an_existing_folder_that_is_no_site_is_refused(dataset: Path, tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(SiteExistsError, match="is not a dataset browser") as info:
        build_site(dataset, mine, params=PARAMS)
    assert isinstance(info.value, FileExistsError)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr", "mine"]


def test_a_failed_build_leaves_the_earlier_site(dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    build_site(dataset, site, params=PARAMS)
    before = {p: (site / p).read_bytes() for p in files(site)}
    real = site_build.build_trial_assets
    calls = []

    def fail_second(*args: object, **kwargs: object) -> object:
        calls.append(args[1])
        if len(calls) == 2:
            raise OSError("disk full")
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(site_build, "build_trial_assets", fail_second)
    with pytest.raises(OSError, match="disk full"):
        build_site(dataset, site, params=SiteParams(tile_width_px=TILE_WIDTH_PX + 8))
    assert {p: (site / p).read_bytes() for p in files(site)} == before  # the earlier site, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr", "site"]  # no staging, no lock left
    with pytest.raises(OSError, match="disk full"):
        calls.clear()
        build_site(dataset, tmp_path / "new", params=PARAMS)
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds.zarr", "site"]


def test_a_killed_build_leaves_staging_that_the_next_build_removes(dataset: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    stale = tmp_path / ".site.partial-0123456789ab"
    (stale / "trials").mkdir(parents=True)
    (stale / "index.html").write_text("half")
    build_site(dataset, site, params=PARAMS)
    assert not stale.exists() and read_record(site).keys() == set(ALL)


def test_cli_browse(dataset: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    runner = CliRunner()
    result = runner.invoke(cli, ["browse", str(dataset), "-o", str(site), "--workers", "2", "--tile-width", "64"])
    assert result.exit_code == 0, result.output
    assert f"wrote {site / 'index.html'}: 4 trials (4 built, 0 unchanged), 1 calibrations" in result.stdout
    result = runner.invoke(cli, ["browse", str(dataset), "-o", str(site), "--tile-width", "64"])
    assert "4 trials (0 built, 4 unchanged)" in result.stdout
    for args, message in [
        (["--query", "fill == 1234"], "selects no trial"),
        (["--query", "fill >"], "error: "),
    ]:
        result = runner.invoke(cli, ["browse", str(dataset), "-o", str(tmp_path / "q"), *args])
        assert result.exit_code == 1 and message in result.stderr and "Traceback" not in result.output
    result = runner.invoke(cli, ["browse", str(tmp_path / "missing.zarr"), "-o", str(tmp_path / "m")])
    assert result.exit_code == 1 and result.stderr.startswith("error: ") and not (tmp_path / "m").exists()
    result = runner.invoke(cli, ["browse", str(dataset), "-o", str(tmp_path / "w"), "--tile-width", "1000"])
    assert result.exit_code == 1 and "frames_per_strip * tile_width_px" in result.stderr  # too tall for WebP
    assert "Traceback" not in result.output and not (tmp_path / "w").exists()
    result = runner.invoke(cli, ["browse", str(dataset), "-o", str(dataset)])
    assert result.exit_code == 1 and "is not a dataset browser" in result.stderr
    assert os.path.isdir(dataset / "trials")


def test_hdf5_dataset(tmp_path: Path) -> None:
    h5 = make_site_dataset(tmp_path / "ds.h5")
    zarr = make_site_dataset(tmp_path / "ds.zarr")
    from_h5 = build_site(h5, tmp_path / "site-h5", params=PARAMS)
    from_zarr = build_site(zarr, tmp_path / "site-zarr", params=PARAMS)
    assert from_h5.trials == from_zarr.trials == ALL
    for tid in ALL:  # the same pictures from the same arrays, whatever the backend
        for name in ("strip-000.webp", "thumb.webp"):
            assert (tmp_path / "site-h5" / "trials" / tid / name).read_bytes() == \
                (tmp_path / "site-zarr" / "trials" / tid / name).read_bytes()
    assert build_site(h5, tmp_path / "site-h5", params=PARAMS).reused == ALL


def test_reduced_thermal_matches_full_registration_reduced(dataset: Path) -> None:
    """The player's thermal view, registered straight onto the reduced grid, against the full-size
    registration of ``uwlpd show`` reduced afterwards: the same picture up to resampling, which
    differs only along the warm disk's sharp edge (a 33 degree step)."""
    from uwlpd.viz.site.frames import reduce_image, reduced_thermal
    from uwlpd.viz.trial import registered_thermal

    with uwlpd.open_dataset(dataset) as ds:
        trial = ds.trials["r-cup-30"]
        thermal_map = ds.calibrations[CALIBRATION_ID].map
        for index in (12, 25, 39):
            small, seen, relative = reduced_thermal(trial, index, thermal_map, (64, 48))
            full, valid, _ = registered_thermal(trial, index, thermal_map)
            expected = reduce_image(full, (64, 48))
            assert not relative and np.array_equal(seen, reduce_image(valid.astype(np.float32), (64, 48)) > 0.5)
            error = np.abs(small - expected)[seen]
            assert np.median(error) < 0.05 and error.mean() < 0.3  # deg C, on values of 22-55 deg C
            assert float(np.ptp(expected[seen])) > 30  # the disk is in view: the check is not vacuous


def test_jpeg_strips(dataset: Path, tmp_path: Path) -> None:
    import cv2

    params = SiteParams(tile_width_px=TILE_WIDTH_PX, image_format="jpeg")
    site = build_site(dataset, tmp_path / "site", query='trial_id == "r-cup-30"', params=params).output
    folder = site / "trials" / "r-cup-30"
    assert sorted(p.name for p in folder.glob("*.jpg")) == ["strip-000.jpg", "strip-001.jpg", "thumb.jpg"]
    assert not list(folder.glob("*.webp"))
    html = (site / "trials" / "r-cup-30.html").read_text()
    assert 'src="r-cup-30/strip-001.jpg"' in html
    strip = cv2.imread(str(folder / "strip-001.jpg"))
    assert strip.shape == (8 * 48, 3 * TILE_WIDTH_PX, 3)  # frames 32-39, 3 views of 64x48
