"""The dataset browser in a real browser: the system chromium, headless, driven by Playwright.

One browser and one site for the module. Skips cleanly where Playwright or chromium is missing
(``tools/setup_system.sh --browser`` and the ``dev`` extra install them).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

import uwlpd
from uwlpd.errors import MissingDependencyError
from uwlpd.viz.site import SiteParams, build_site
from uwlpd.viz.site.browser import chromium_path
from uwlpd.viz.site.frames import color_tile, tile_size

from .site_data import CALIBRATION_ID, ROBOT, SIM_ID, TILE_WIDTH_PX, make_site_dataset

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed (the dev extra)")
try:
    CHROMIUM = chromium_path()  # the system chromium, as tools/site_screenshots.py uses it
except MissingDependencyError as exc:
    pytest.skip(str(exc), allow_module_level=True)

PARAMS = SiteParams(tile_width_px=TILE_WIDTH_PX)

# Every <img> of the page decoded to a picture: the check that finds broken or missing assets.
BROKEN_IMAGES_JS = "() => Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0))" \
                   ".map(i => i.getAttribute('src'))"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_site_dataset(tmp_path_factory.mktemp("site-ds") / "ds.zarr")


@pytest.fixture(scope="module")
def site(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_site(dataset, tmp_path_factory.mktemp("site") / "site", params=PARAMS).output


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=CHROMIUM, headless=True)
        yield launched
        launched.close()


class Visit:
    """A page with every request, console message and page error recorded; only file:// may load."""

    def __init__(self, browser: Any) -> None:
        self.context = browser.new_context(viewport={"width": 1280, "height": 900}, device_scale_factor=1)
        self.page = self.context.new_page()
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"console {m.type}: {m.text}")
                     if m.type in ("error", "warning") else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        self.context.route("**/*", self._route)

    def _route(self, route: Any) -> None:
        url = route.request.url
        self.requests.append(url)
        if url.startswith("file://"):
            route.continue_()
        else:
            route.abort()

    def open(self, path: Path, fragment: str = "") -> Any:
        self.page.goto(path.as_uri() + fragment)
        self.page.wait_for_selector("body[data-ready]")
        self.page.wait_for_load_state("load")
        return self.page

    def close(self) -> None:
        self.context.close()


@pytest.fixture
def visit(browser: Any) -> Iterator[Visit]:
    v = Visit(browser)
    yield v
    v.close()


def visible_ids(page: Any) -> list[str]:
    return list(page.eval_on_selector_all("#trials tbody tr:not([hidden])", "rs => rs.map(r => r.dataset.trialId)"))


def test_index_loads_from_file_with_no_error_and_no_network(visit: Visit, site: Path, dataset: Path) -> None:
    page = visit.open(site / "index.html")
    assert visit.errors == []
    assert visit.requests and all(u.startswith("file://") for u in visit.requests), visit.requests
    assert any(u.endswith("assets/site.js") for u in visit.requests)
    assert page.evaluate(BROKEN_IMAGES_JS) == []
    with uwlpd.open_dataset(dataset) as ds:
        ids = ds.trial_ids
        assert visible_ids(page) == ids  # the table shows every trial
        assert page.inner_text("#shown-count") == f"{len(ids)} of {len(ids)} trials"
        assert ds.info.version in page.inner_text(".info")
        assert f"uwlpd format {'.'.join(map(str, ds.format_version))}" in page.inner_text(".info")
    assert page.locator(f"a[href='calibrations/{CALIBRATION_ID}.html']").count() == 1


def test_filters_narrow_the_table_to_the_query(visit: Visit, site: Path, dataset: Path) -> None:
    page = visit.open(site / "index.html")
    with uwlpd.open_dataset(dataset) as ds:
        page.select_option("select[data-var='source']", "mug")
        assert visible_ids(page) == sorted(ds.query('source == "mug"')) == ["r-mug-60", "r-mug-90"]
        page.select_option("select[data-var='fill']", "90")
        assert visible_ids(page) == ds.query('source == "mug" and fill == 90') == ["r-mug-90"]
        assert page.inner_text("#shown-count") == f"1 of {len(ds.trial_ids)} trials"
        page.click("#filter-reset")
        assert visible_ids(page) == ds.trial_ids
    page.fill("#filter-text", "scene3")
    assert visible_ids(page) == [SIM_ID]
    page.click("#filter-reset")
    page.click(".bar[data-var='fill'][data-value='30']")  # a bar of the counts filters too
    assert visible_ids(page) == ["r-cup-30"]


def test_columns_sort(visit: Visit, site: Path) -> None:
    page = visit.open(site / "index.html")
    frames = page.locator("th", has_text="frames").locator("button")
    frames.click()
    expected = sorted([*ROBOT, SIM_ID], key=lambda t: ROBOT[t][2] if t in ROBOT else 10)
    assert visible_ids(page) == expected
    frames.click()
    assert visible_ids(page) == expected[::-1]


def _screenshot_rgb(page: Any, selector: str) -> np.ndarray:
    """The element's pixels; its box is snapped to whole pixels as Chromium paints it."""
    box = page.locator(selector).bounding_box()
    clip = {"x": round(box["x"]), "y": round(box["y"]), "width": round(box["width"]), "height": round(box["height"])}
    png = page.screenshot(clip=clip)
    bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    return np.asarray(bgr[..., ::-1])


def _mad(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


@pytest.mark.parametrize("k", [0, 17, 33, 39])
def test_player_shows_frame_k(visit: Visit, site: Path, dataset: Path, k: int) -> None:
    tid = "r-cup-30"
    page = visit.open(site / "trials" / f"{tid}.html")
    page.select_option("#zoom", "1")  # one picture pixel per screen pixel
    page.fill("#scrub", str(k))
    player = page.locator("#player")
    assert player.get_attribute("data-frame") == str(k) and player.get_attribute("data-zoom") == "1"
    strip = f"{tid}/strip-{k // PARAMS.frames_per_strip:03d}.webp"
    assert player.get_attribute("data-strip") == strip
    assert page.locator("img.strip.current").get_attribute("src") == strip
    shown = _screenshot_rgb(page, "#viewport")
    with uwlpd.open_dataset(dataset) as ds:
        trial = ds.trials[tid]
        w, h = tile_size(trial, PARAMS)
        assert shown.shape[:2] == (h, 3 * w)  # color + liquid, depth, thermal at 1:1 pixels

        def expected(i: int) -> np.ndarray:
            return color_tile(trial.color[i], trial.labels.liquid[i], (w, h), PARAMS)

        stored = cv2.imread(str(site / "trials" / strip))[..., ::-1]
        row = k % PARAMS.frames_per_strip
        stored_tile = stored[row * h:(row + 1) * h, :w]
        # The browser shows the stored picture: what it draws differs from our own decode of the
        # same WebP by decoder rounding only (libwebp both; < 1 level on average).
        assert _mad(shown[:, :w], stored_tile) < 1.0
        # and the stored picture is frame k reduced: no further from it than lossy coding put it
        # (measured here by our own decode) plus that rounding, and of all the trial's frames,
        # frame k is the nearest (the white bar moves 3 px a frame, the disk grows), by more than the
        # 1 level that decoding may add (the noise of the generated frames makes lossy coding cost
        # ~7 levels on average, and both sides of the comparison carry it alike).
        coding = _mad(stored_tile, expected(k))
        distances = [_mad(shown[:, :w], expected(i)) for i in range(len(trial))]
        assert distances[k] <= coding + 1.0
        assert int(np.argmin(distances)) == k
        assert min(d for i, d in enumerate(distances) if i != k) > distances[k] + 1.0


def test_liquid_area_plot_matches_the_labels(visit: Visit, site: Path, dataset: Path) -> None:
    for tid in [*ROBOT, SIM_ID]:
        page = visit.open(site / "trials" / f"{tid}.html")
        plotted = page.get_attribute("#area-plot", "data-values")
        assert plotted is not None
        with uwlpd.open_dataset(dataset) as ds:
            liquid = ds.trials[tid].labels["liquid"]
            truth = [int((liquid[i] > 0).sum()) for i in range(len(liquid))]
            onset = ds.trial_meta(tid).quality
        assert [int(v) for v in plotted.split(",")] == truth
        assert page.get_attribute("#area-plot polyline.series", "data-points") == str(len(truth))
        onset_frame = onset.onset_frame if onset else None
        assert page.locator("#area-plot line.onset").count() == (0 if onset_frame is None else 1)
        if onset_frame is not None:
            assert page.text_content("#area-plot text.onset-label") == f"onset {onset_frame}"
        assert visit.errors == []


def test_prev_next_and_calibration_pages(visit: Visit, site: Path) -> None:
    page = visit.open(site / "trials" / "r-mug-60.html")
    for link, target in [("#next-trial", "r-mug-90"), ("#prev-trial", "r-mug-60"), ("#prev-trial", "r-cup-30")]:
        with page.expect_navigation():
            page.click(link)
        page.wait_for_selector("body[data-ready]")
        assert page.url.split("#")[0].endswith(f"/trials/{target}.html")
    assert page.locator("#prev-trial").count() == 0  # the first trial has no previous one
    page = visit.open(site / "calibrations" / f"{CALIBRATION_ID}.html")
    assert page.evaluate(BROKEN_IMAGES_JS) == []
    assert page.locator("img").count() == 2  # the overlay and the detection sheet
    assert page.get_attribute(".hbar[data-view='v1']", "data-rmse") == "0.22"
    assert visit.errors == [] and all(u.startswith("file://") for u in visit.requests)


def test_missing_asset_is_detected(visit: Visit, site: Path, tmp_path: Path) -> None:
    broken = tmp_path / "site"
    shutil.copytree(site, broken)
    strip = broken / "trials" / "r-cup-30" / "strip-001.webp"
    strip.unlink()
    (broken / "trials" / "r-mug-60" / "thumb.webp").write_bytes(b"not a picture")
    page = visit.open(broken / "trials" / "r-cup-30.html")
    assert page.evaluate(BROKEN_IMAGES_JS) == ["r-cup-30/strip-001.webp"]
    assert page.get_attribute("body", "data-broken-assets") == "1"
    assert "failed to load" in page.inner_text("#broken-banner")
    page = visit.open(broken / "index.html")
    assert page.evaluate(BROKEN_IMAGES_JS) == ["trials/r-mug-60/thumb.webp"]
    intact = visit.open(site / "trials" / "r-cup-30.html")
    assert intact.evaluate(BROKEN_IMAGES_JS) == [] and intact.get_attribute("body", "data-broken-assets") is None
