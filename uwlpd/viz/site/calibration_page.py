"""A calibration page: the overlay on a trial frame, the stored corners of every view, residuals per view.

A dataset keeps a calibration's fit and the corners of the views it used, not the board images,
so the overlay is drawn on a frame of a trial that uses the calibration (its thermal edges
registered over the color frame: they fall on the objects' edges when the calibration holds) and
the detection sheet shows each view's corners (:func:`uwlpd.viz.calibration.stored_views_sheet`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uwlpd.meta.calibration import Calibration
from uwlpd.store.dataset import Dataset
from uwlpd.viz.calibration import overlay_image, stored_views_sheet
from uwlpd.viz.images import write_png
from uwlpd.viz.site.frames import reduce_image
from uwlpd.viz.site.markup import esc, facts, page, section

OVERLAY_WIDTH_PX = 720
"""Width of the overlay picture at most, px."""


def write_calibration_page(folder: Path, ds: Dataset, calibration: Calibration,
                           pages: Mapping[str, Mapping[str, Any]]) -> str:
    """Write ``<id>.html`` and its pictures (``<id>/``) into ``folder``; return the page's name."""
    cid = calibration.id
    pictures = folder / cid
    pictures.mkdir(parents=True)
    users = sorted(t for t, d in pages.items() if d.get("calibration_id") == cid)
    overlay = _overlay(pictures, ds, calibration, users, pages)
    sheet = stored_views_sheet(calibration)
    if sheet is not None:
        write_png(pictures / "views.png", sheet, compression=9)
    body = "\n".join([
        "<nav class=\"crumbs\"><a href=\"../index.html\">↑ all trials</a></nav>",
        f"<header class=\"top\"><h1>{esc(cid)} <span class=\"version\">calibration</span></h1></header>",
        section("Fit", facts(_fit_rows(calibration))),
        section("Residuals per view", _residuals(calibration)),
        section("Overlay", _overlay_html(cid, overlay)),
        section("Detection sheet", _sheet_html(cid, sheet is not None)),
        section("Trials using it", "<ul class=\"inline\">" + "".join(
            f"<li><a href=\"../trials/{esc(t)}.html\">{esc(t)}</a></li>" for t in users) + "</ul>"),
    ])
    name = f"{cid}.html"
    (folder / name).write_text(page(f"{cid} – calibration", body, kind="calibration", root="../"))
    return name


def _overlay(pictures: Path, ds: Dataset, calibration: Calibration, users: list[str],
             pages: Mapping[str, Mapping[str, Any]]) -> str | None:
    for tid in users:
        trial = ds.trials[tid]
        if "thermal" not in trial.arrays:
            continue
        index = int(pages[tid]["thumb_frame"])
        image = overlay_image(trial.color[index], trial.thermal[index], calibration.map)
        height, width = image.shape[:2]
        if width > OVERLAY_WIDTH_PX:
            image = reduce_image(image, (OVERLAY_WIDTH_PX, round(height * OVERLAY_WIDTH_PX / width)))
        write_png(pictures / "overlay.png", image, compression=9)
        return f"{tid}, frame {index}"
    return None


def _fit_rows(calibration: Calibration) -> list[tuple[str, object]]:
    meta = calibration.meta
    affine = "  ".join("[" + ", ".join(f"{v:.4g}" for v in row) + "]" for row in meta.affine)
    rmse_t = f"{meta.rmse_thermal_px:.3f} thermal px" if meta.rmse_thermal_px is not None else None
    return [
        ("mapping", meta.mapping), ("affine (thermal → color)", affine),
        ("parallax", None if meta.parallax_px_m is None else
         f"{meta.parallax_px_m[0]:.2f}, {meta.parallax_px_m[1]:.2f} px·m at {meta.reference_depth_m} m"),
        ("RMSE", f"{meta.rmse_px:.3f} color px"), ("RMSE (thermal)", rmse_t),
        ("views used", len(meta.frames_used)), ("views rejected", ", ".join(meta.frames_rejected) or "none"),
        ("board", f"{meta.board.cols}×{meta.board.rows} inner corners"),
        ("color image", "×".join(map(str, meta.color_size))), ("thermal image", "×".join(map(str, meta.thermal_size))),
        ("lenses", ", ".join(f"{n} ({lens.source})" for n, lens in
                             (("thermal", meta.thermal_lens), ("color", meta.color_lens)) if lens) or "pinhole"),
        ("source", meta.source or None), ("created", meta.created or None), ("uwlpd", meta.uwlpd_version or None),
    ]


def _residuals(calibration: Calibration) -> str:
    meta = calibration.meta
    model = meta.models.get(meta.mapping)
    values = model.frame_rmse_thermal_px if model and model.frame_rmse_thermal_px else meta.frame_rmse_px
    unit = "thermal px" if model and model.frame_rmse_thermal_px else "color px"
    if not values:
        return "<p>No per-view residuals were stored.</p>"
    most = max(max(values.values()), 1e-9)
    bars = "".join(
        f"<div class=\"hbar\" data-view=\"{esc(v)}\" data-rmse=\"{r:.6g}\"><span class=\"label\">{esc(v)}</span>"
        f"<span class=\"track\"><span class=\"fill\" style=\"width:{100 * r / most:.1f}%\"></span></span>"
        f"<span class=\"n\">{r:.3f}</span></div>" for v, r in sorted(values.items()))
    rejected = f"<p class=\"note\">Rejected as outliers: {esc(', '.join(meta.frames_rejected))}.</p>" \
        if meta.frames_rejected else ""
    return f"<p class=\"note\">RMSE of each view under the fitted {esc(meta.mapping)}, {unit}.</p>" \
           f"<div class=\"hbars\">{bars}</div>{rejected}"


def _overlay_html(cid: str, where: str | None) -> str:
    if where is None:
        return "<p>No trial shown here has thermal frames to draw the overlay on.</p>"
    return (f"<figure><img class=\"overlay\" src=\"{esc(cid)}/overlay.png\" alt=\"overlay of {esc(where)}\">"
            "<figcaption>Thermal edges "
            f"(red) registered over the color frame ({esc(where)}): they lie on the objects' edges when the "
            "calibration holds.</figcaption></figure>")


def _sheet_html(cid: str, present: bool) -> str:
    if not present:
        return "<p>This calibration keeps no corners of its views.</p>"
    return (f"<figure><img src=\"{esc(cid)}/views.png\" alt=\"corners of every view\"><figcaption>Each view used: "
            "color corners (green), thermal corners mapped to color (red crosses), the residual drawn 10× longer "
            "(amber). The board images themselves are not stored in a dataset.</figcaption></figure>")
