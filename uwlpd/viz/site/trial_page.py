"""A trial page: the player, liquid area over time with the onset, sync quality, variables,
ground-truth parameters and provenance, links to the previous and next trial."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from uwlpd.viz.site.markup import esc, facts, facts_html, mapping_rows, page, section


def trial_html(data: Mapping[str, Any], prev_id: str | None, next_id: str | None) -> str:
    """The page of one trial from its page data (:mod:`uwlpd.viz.site.trial_assets`)."""
    tid = str(data["id"])
    body = "\n".join([
        _header(data, prev_id, next_id),
        _player(data),
        "<div class=\"plots\">" + section("Liquid area", _area_intro(data) + "<svg id=\"area-plot\" class=\"plot\">"
                                          "</svg>" + _area_facts(data), "plot-area") +
        section("Sync quality", _sync_intro(data) + "<svg id=\"sync-plot\" class=\"plot\"></svg>"
                + _quality(data), "plot-sync") + "</div>",
        "<div class=\"meta\"><div>" + section("Variables", facts(mapping_rows(data["variables"]))) +
        section("Provenance", _provenance(data)) + "</div><div>" + section("Ground truth", _groundtruth(data)) +
        "</div></div>",
    ])
    return page(f"{tid} – trial", body, kind="trial", root="../", data=dict(data))


def _header(data: Mapping[str, Any], prev_id: str | None, next_id: str | None) -> str:
    tid = str(data["id"])
    prev_link = (f"<a rel=\"prev\" id=\"prev-trial\" href=\"{esc(prev_id)}.html\">← {esc(prev_id)}</a>"
                 if prev_id else "<span class=\"off\">← first trial</span>")
    next_link = (f"<a rel=\"next\" id=\"next-trial\" href=\"{esc(next_id)}.html\">{esc(next_id)} →</a>"
                 if next_id else "<span class=\"off\">last trial →</span>")
    chips = "".join(f"<span class=\"chip\"><b>{esc(k)}</b> {esc(v)}</span>" for k, v in data["variables"].items()
                    if v is not None and k in _CHIPS)
    description = f"<p class=\"lead\">{esc(data['description'])}</p>" if data.get("description") else ""
    return (f"<nav class=\"crumbs\"><a href=\"../index.html\">↑ all trials</a>{prev_link}{next_link}</nav>\n"
            f"<header class=\"top\"><h1>{esc(tid)} <span class=\"version\">{esc(data['domain'])}</span></h1>"
            f"<div class=\"chips\">{chips}</div>{description}</header>")


_CHIPS = ("arm", "source", "target", "fill", "trajectory", "motion", "collection", "camera_azimuth",
          "camera_height", "camera_distance")


def _player(data: Mapping[str, Any]) -> str:
    width, height = data["tile"]
    captions = "".join(f"<div class=\"caption\" style=\"width:{width}px\"><b>{esc(v['name'])}</b>"
                       f"<span>{esc(v['legend'])}</span></div>" for v in data["views"])
    strips = "".join(
        f"<img class=\"strip{' current' if i == 0 else ''}\" src=\"{esc(data['id'])}/{esc(s['src'])}\" "
        f"data-strip=\"{i}\" width=\"{width * len(data['views'])}\" height=\"{height * s['frames']}\" alt=\"frames "
        f"{i * data['frames_per_strip']}-{i * data['frames_per_strip'] + s['frames'] - 1}\" "
        "\">"
        for i, s in enumerate(data["strips"]))
    last = data["frames"] - 1
    return (
        f"<section class=\"player\" id=\"player\" data-frame=\"0\" data-frames=\"{data['frames']}\">"
        f"<div class=\"captions\">{captions}</div>"
        f"<div class=\"viewport\" id=\"viewport\" style=\"width:{width * len(data['views'])}px;height:{height}px\">"
        f"{strips}</div>"
        "<div class=\"controls\"><button type=\"button\" id=\"play\" title=\"play / pause (space)\">▶</button>"
        "<button type=\"button\" id=\"step-back\" title=\"previous frame (←)\">‹</button>"
        "<button type=\"button\" id=\"step-next\" title=\"next frame (→)\">›</button>"
        f"<input type=\"range\" id=\"scrub\" min=\"0\" max=\"{last}\" value=\"0\" step=\"1\" aria-label=\"frame\">"
        f"<span id=\"frame-label\" class=\"frame-label\">frame 0 / {last}</span>"
        "<select id=\"speed\" aria-label=\"speed\"><option value=\"0.25\">¼×</option><option value=\"0.5\">½×</option>"
        "<option value=\"1\" selected>1×</option><option value=\"2\">2×</option></select>"
        "<select id=\"zoom\" aria-label=\"zoom\"><option value=\"fit\" selected>fit</option>"
        "<option value=\"1\">100 %</option>"
        "<option value=\"1.5\">150 %</option><option value=\"2\">200 %</option></select></div></section>"
    )


def _area_intro(data: Mapping[str, Any]) -> str:
    area = data["area_px"]
    width, height = data["size"]
    onset = data["onset_frame"]
    source = {"metadata": "given by the recording", "detected": "detected from the thermal frames"}.get(
        str(data.get("onset_source")), "")
    onset_text = (f"Liquid onset at frame {onset} ({source}), dashed." if onset is not None
                  else "No liquid onset: the source was empty or no liquid was seen.")
    peak = max(area) if area else 0
    return (f"<p class=\"note\">Pixels labelled liquid (<code>labels/liquid</code>) per frame, of {width}×{height}; "
            f"peak {peak} px ({100 * peak / (width * height):.1f} %). {esc(onset_text)} "
            "Click the plot to go to a frame.</p>")


def _area_facts(data: Mapping[str, Any]) -> str:
    area = data["area_px"]
    with_liquid = [i for i, a in enumerate(area) if a > 0]
    rows = [
        ("frames with liquid", f"{len(with_liquid)} of {len(area)}"),
        ("first / last liquid frame", f"{with_liquid[0]} / {with_liquid[-1]}" if with_liquid else None),
        ("peak at frame", int(max(range(len(area)), key=lambda i: area[i])) if with_liquid else None),
    ]
    return facts(rows, "facts compact")


def _sync_intro(data: Mapping[str, Any]) -> str:
    return (f"<p class=\"note\">Time between consecutive color frames (median {data['median_interval_ms']:.1f} ms, "
            "dotted); an interval longer than 1.5× the median is a gap where a frame was dropped (red).</p>")


def _quality(data: Mapping[str, Any]) -> str:
    quality = data.get("quality")
    if not quality:
        gaps = data.get("gap_frames") or []
        return f"<p>Gaps in the color stamps: {len(gaps)}. No other sync figures were recorded for this trial.</p>"
    gaps = data.get("gap_frames") or []
    shown = ", ".join(map(str, gaps[:8])) + (", …" if len(gaps) > 8 else "")
    rows = [
        ("gaps in the stamps", f"{len(gaps)} (before frame {shown})" if gaps else "0"),
        ("frames on the color clock", quality.get("frames")),
        ("missing color frames (recorded)", quality.get("dropped_color")),
        ("frames without depth", quality.get("unmatched_depth")),
        ("frames without thermal", quality.get("unmatched_thermal")),
        ("worst depth offset", _ms(quality.get("max_residual_depth_ns"))),
        ("worst thermal offset", _ms(quality.get("max_residual_thermal_ns"))),
        ("pixels the thermal camera sees", _percent(quality.get("valid_fraction"))),
    ]
    return facts(rows, "facts compact two-col")


def _groundtruth(data: Mapping[str, Any]) -> str:
    prov = data.get("provenance") or {}
    params = prov.get("groundtruth") or {}
    steps = prov.get("steps") or []
    if not params and not steps:
        return "<p>The labels record no ground-truth parameters (simulated labels come from the renderer).</p>"
    head = f"<p class=\"note\">Steps: {esc(' → '.join(steps))}</p>" if steps else ""
    return head + facts(mapping_rows(params), "facts compact")


def _provenance(data: Mapping[str, Any]) -> str:
    prov = data.get("provenance") or {}
    cid = data.get("calibration_id")
    calib = f"<a href=\"../calibrations/{esc(cid)}.html\">{esc(cid)}</a>" if cid else esc(None)
    rows = [("calibration", calib), ("written", esc(prov.get("created"))),
            ("by", esc(f"{prov.get('tool', '')} {prov.get('uwlpd_version', '')}".strip() or None)),
            ("near_m", esc(data.get("near_m"))), ("arrays", esc(", ".join(data.get("arrays", []))))]
    inputs = "".join(f"<li><code>{esc(i['path'])}</code> {i['size_bytes']:,} B, sha256 "
                     f"<code title=\"{esc(i['sha256'])}\">{esc(i['sha256'][:12])}…</code></li>"
                     for i in prov.get("inputs") or [])
    return facts_html(rows) + (f"<h3>Inputs</h3><ul class=\"inputs\">{inputs}</ul>" if inputs else "")


def _ms(value_ns: object) -> str | None:
    return None if value_ns is None else f"{float(str(value_ns)) / 1e6:.1f} ms"


def _percent(value: object) -> str | None:
    return None if value is None else f"{100 * float(str(value)):.1f} %"
