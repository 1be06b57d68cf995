"""Everything a trial page shows, built once per trial: image strips, thumbnail, page data.

A trial's folder in the site is ``trials/<id>/`` with ``strip-NNN.jpg`` (frames
``NNN * frames_per_strip ...``, one row each), ``thumb.jpg`` and ``page.json``, the data the
page embeds (liquid area per frame, frame intervals, variables, provenance). The page itself is
rendered from ``page.json`` on every build (its prev/next links change as trials come and go).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from uwlpd.meta.calibration import Calibration
from uwlpd.store.dataset import Dataset, Trial
from uwlpd.viz.site.frames import TrialViews, color_tile, encode_image, reduce_image
from uwlpd.viz.site.params import SiteParams

PAGE_DATA = "page.json"
"""Name of a trial's page data in its asset folder."""
GAP_FACTOR = 1.5
"""A color-frame interval longer than this times the median is a gap (a dropped frame)."""


def strip_name(index: int, params: SiteParams) -> str:
    """File name of image strip ``index``."""
    return f"strip-{index:03d}{params.suffix}"


def build_trial_assets(dataset: Dataset, trial_id: str, folder: Path, params: SiteParams) -> dict[str, Any]:
    """Write trial ``trial_id``'s strips, thumbnail and page data into the new ``folder``.

    Returns:
        The page data (also written to ``folder / page.json``).
    """
    trial = dataset.trials[trial_id]
    calibration = _calibration(dataset, trial)
    views = TrialViews(trial, calibration.map if calibration else None, params)
    folder.mkdir(parents=True)
    n = len(trial)
    strips = []
    for s, start in enumerate(range(0, n, params.frames_per_strip)):
        rows = [views.row(i) for i in range(start, min(n, start + params.frames_per_strip))]
        name = strip_name(s, params)
        _write(folder / name, encode_image(np.concatenate(rows, axis=0), params, str(folder / name)))
        strips.append({"src": name, "frames": len(rows)})
    area_px = liquid_area_px(trial)
    thumb_frame = int(np.argmax(area_px)) if any(area_px) else n // 2
    _write_thumb(trial, thumb_frame, folder / f"thumb{params.suffix}", params)
    data = _page_data(trial, views, strips, area_px, thumb_frame, calibration)
    _write(folder / PAGE_DATA, json.dumps(data, sort_keys=True).encode())
    return data


def liquid_area_px(trial: Trial) -> list[int]:
    """Liquid pixels of every frame at full size: ``(labels/liquid[i] > 0).sum()``."""
    liquid = trial.labels.liquid
    n, step = len(liquid), 64
    return [int(v) for s in range(0, n, step) for v in (np.asarray(liquid[s:s + step]) > 0).sum(axis=(1, 2))]


def _calibration(dataset: Dataset, trial: Trial) -> Calibration | None:
    cid = trial.meta.calibration_id
    return dataset.calibrations[cid] if cid is not None and cid in dataset.calibration_ids else None


def _write_thumb(trial: Trial, index: int, path: Path, params: SiteParams) -> None:
    height, width = trial.color.shape[1:3]
    size = (params.thumb_width_px, max(1, round(height * params.thumb_width_px / width)))
    tile = color_tile(trial.color[index], trial.labels.liquid[index], size, params)
    _write(path, encode_image(tile, params, str(path)))


def _page_data(trial: Trial, views: TrialViews, strips: list[dict[str, Any]], area_px: list[int],
               thumb_frame: int, calibration: Calibration | None) -> dict[str, Any]:
    meta = trial.meta
    time_ns = np.asarray(trial.time_ns[...], np.int64)
    quality = meta.quality
    onset = meta.onset_frame if meta.onset_frame is not None else (quality.onset_frame if quality else None)
    height, width = trial.color.shape[1:3]
    intervals_ns = np.diff(time_ns)
    median_ns = float(np.median(intervals_ns)) if len(intervals_ns) else 0.0
    long_gaps = [int(i) + 1 for i in np.flatnonzero(intervals_ns > GAP_FACTOR * median_ns)] if median_ns else []
    return {
        "id": trial.id, "domain": meta.domain, "frames": len(trial), "description": meta.description,
        "size": [width, height], "tile": list(views.size), "frames_per_strip": views.params.frames_per_strip,
        "thumb": f"thumb{views.params.suffix}", "strips": strips,
        "views": [{"name": v.name, "legend": v.legend} for v in views.views],
        "time_s": [round(float(t), 4) for t in (time_ns - time_ns[0]) / 1e9] if len(time_ns) else [],
        "area_px": area_px, "onset_frame": onset, "thumb_frame": thumb_frame,
        "gap_frames": long_gaps, "median_interval_ms": round(median_ns / 1e6, 3),
        "onset_source": "metadata" if meta.onset_frame is not None else ("detected" if onset is not None else None),
        "variables": meta.variables.model_dump(mode="json"),
        "quality": quality.model_dump(mode="json") if quality else None,
        "provenance": meta.provenance.model_dump(mode="json") if meta.provenance else None,
        "calibration_id": meta.calibration_id if calibration else None,
        "near_m": meta.near_m, "arrays": sorted(trial.arrays),
    }


def _write(path: Path, data: bytes) -> None:
    with open(path, "xb") as fh:
        fh.write(data)


def folder_bytes(folder: Path) -> int:
    """Total size of the files in ``folder`` (not below it), bytes."""
    return sum(e.stat().st_size for e in os.scandir(folder) if e.is_file())


__all__ = ["PAGE_DATA", "build_trial_assets", "folder_bytes", "liquid_area_px", "reduce_image", "strip_name"]
