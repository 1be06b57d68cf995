"""``release build --site``: the dataset browser inside a release, in its manifest, linked from the card."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from uwlpd.cli.main import cli
from uwlpd.release import verify_release
from uwlpd.release.build import build_release
from uwlpd.release.manifest import CARD_NAME, MANIFEST_NAME
from uwlpd.viz.site import SiteParams, build_site


def test_release_with_site(tmp_path: Path, dataset: Path) -> None:
    out = tmp_path / "rel"
    result = CliRunner().invoke(cli, ["release", "build", str(dataset), "--version", "1.0.0", "-o", str(out),
                                      "--site", "--workers", "2"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    site_files = sorted(f for f in manifest["files"] if f.startswith("site/"))
    on_disk = sorted(str(p.relative_to(out)) for p in (out / "site").rglob("*") if p.is_file())
    assert site_files == on_disk and "site/index.html" in site_files
    assert {f"site/trials/{t}.html" for t in ("r0", "r1", "r2", "s0")} <= set(site_files)
    card = (out / CARD_NAME).read_text()
    assert "[site/index.html](site/index.html)" in card and "## Browse the trials" in card
    index = (out / "site" / "index.html").read_text()
    assert "1.0.0" in index  # the release's content version, not the dataset's 0.0.1
    assert not [p for p in out.rglob(".*")]  # no staging or lock left
    assert verify_release(out).ok
    (out / "site" / "trials" / "r1.html").write_text("changed")
    report = verify_release(out, digests=False)
    assert not report.ok and any("site/trials/r1.html" in line for line in report.problems())


def test_release_without_site_has_none(tmp_path: Path, dataset: Path) -> None:
    build_release(dataset, tmp_path / "rel", "1.0.0")
    assert not (tmp_path / "rel" / "site").exists()
    assert "site/index.html" not in (tmp_path / "rel" / CARD_NAME).read_text()


def test_site_builder_is_passed_the_release_store(tmp_path: Path, dataset: Path) -> None:
    seen: list[tuple[Path, Path]] = []

    def builder(store: Path, folder: Path) -> None:
        seen.append((store, folder))
        build_site(store, folder, params=SiteParams(tile_width_px=32))

    manifest = build_release(dataset, tmp_path / "rel", "1.0.0", site=builder)
    assert [(s.name, f.name) for s, f in seen] == [("dataset.zarr", "site")]
    assert manifest.files["site/build-record.json"].size > 0
