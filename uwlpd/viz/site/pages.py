"""Write every page of a site: the index, one page per trial and calibration, the script and style."""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from uwlpd.store.dataset import Dataset
from uwlpd.viz.site.calibration_page import write_calibration_page
from uwlpd.viz.site.index_page import TRIALS_DIR, index_html
from uwlpd.viz.site.params import SiteParams
from uwlpd.viz.site.trial_page import trial_html

ASSETS = ("site.css", "site.js")
"""The site's own style and script (``uwlpd/viz/site/assets``), copied into ``assets/``."""


def write_pages(site: Path, ds: Dataset, pages: Mapping[str, Mapping[str, Any]], params: SiteParams,
                query: str | None) -> list[str]:
    """Write the pages of the trials ``pages`` (id -> page data, sorted ids) into ``site``, whose
    ``trials/<id>/`` asset folders exist; return the calibrations that got a page."""
    (site / "assets").mkdir()
    for name in ASSETS:
        with resources.as_file(resources.files("uwlpd.viz.site") / "assets" / name) as src:
            shutil.copyfile(src, site / "assets" / name)
    ids = sorted(pages)
    for i, tid in enumerate(ids):
        prev_id = ids[i - 1] if i > 0 else None
        next_id = ids[i + 1] if i + 1 < len(ids) else None
        (site / TRIALS_DIR / f"{tid}.html").write_text(trial_html(pages[tid], prev_id, next_id))
    used = sorted({str(d["calibration_id"]) for d in pages.values() if d.get("calibration_id")})
    for cid in used:
        write_calibration_page(site / "calibrations", ds, ds.calibrations[cid], pages)
    wanted = set(ids)
    rows = [r for r in ds.catalog.rows if r["trial_id"] in wanted]
    (site / "index.html").write_text(index_html(ds, rows, pages, used, query))
    return used
