"""The index page: dataset facts, calibrations, counts per variable, the sortable, filterable trial table."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

from uwlpd.meta.trial import variable_names
from uwlpd.store.dataset import Dataset
from uwlpd.viz.site.markup import esc, facts_html, page, section

TRIALS_DIR = "trials"


def table_variables(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The variables the trial table shows: those of the domains present with at least one value."""
    names: list[str] = []
    for domain in ("robot", "sim"):
        if any(r.get("domain") == domain for r in rows):
            names += [n for n in variable_names(domain) if n not in names]
    return [n for n in names if any(r.get(n) is not None for r in rows)]


def index_html(ds: Dataset, rows: Sequence[Mapping[str, Any]], pages: Mapping[str, Mapping[str, Any]],
               calibrations: list[str], query: str | None) -> str:
    """The index page of the trials ``rows`` (catalog rows), with their page data ``pages``."""
    variables = table_variables(rows)
    body = "\n".join([
        _header(ds, rows, pages, query),
        section("Calibrations", _calibrations(ds, calibrations)),
        section("Trials by variable", _counts(rows, variables), "counts"),
        section("Trials", _filters(rows, variables) + _table(rows, pages, variables), "trials"),
    ])
    data = {"variables": variables, "trials": [r["trial_id"] for r in rows]}
    return page(f"{ds.info.name} {ds.info.version}", body, kind="index", root="", data=data)


def _header(ds: Dataset, rows: Sequence[Mapping[str, Any]], pages: Mapping[str, Mapping[str, Any]],
            query: str | None) -> str:
    info = ds.info
    frames = sum(int(p["frames"]) for p in pages.values())
    domains = Counter(str(r.get("domain")) for r in rows)
    shown = ", ".join(f"{n} {d}" for d, n in sorted(domains.items()))
    fmt = ".".join(map(str, ds.format_version))
    facts = [
        ("Content version", esc(info.version)), ("Format", f"uwlpd format {esc(fmt)} ({esc(ds.format)})"),
        ("Trials", f"{len(rows)} ({esc(shown)}), {frames} frames"), ("License", esc(info.license)),
        ("Authors", esc(", ".join(info.authors) or None)), ("Created", esc(info.created or None)),
    ]
    if info.homepage:
        facts.append(("Homepage", f'<a href="{esc(info.homepage)}">{esc(info.homepage)}</a>'))
    if query:
        facts.append(("Selection", f"<code>{esc(query)}</code>"))
    citation = f"<details><summary>Citation</summary><pre>{esc(info.citation)}</pre></details>" if info.citation else ""
    description = f"<p class=\"lead\">{esc(info.description)}</p>" if info.description else ""
    return (f"<header class=\"top\"><h1>{esc(info.name)} <span class=\"version\">{esc(info.version)}</span></h1>"
            f"{description}</header>\n<section class=\"info\">{facts_html(facts)}{citation}</section>")


def _calibrations(ds: Dataset, ids: list[str]) -> str:
    if not ids:
        return "<p>The trials shown use no calibration.</p>"
    items = []
    for cid in ids:
        meta = ds.calibrations[cid].meta
        rmse = (f"{meta.rmse_thermal_px:.2f} thermal px" if meta.rmse_thermal_px is not None
                else f"{meta.rmse_px:.2f} px")
        items.append(f"<li><a href=\"calibrations/{esc(cid)}.html\">{esc(cid)}</a>: {esc(meta.mapping)}, "
                     f"RMSE {esc(rmse)} over {len(meta.frames_used)} views</li>")
    return "<ul class=\"calibrations\">" + "".join(items) + "</ul>"


def _counts(rows: Sequence[Mapping[str, Any]], variables: list[str]) -> str:
    charts = []
    for name in variables:
        counter = Counter(_text(r.get(name)) for r in rows if r.get(name) is not None)
        most = max(counter.values())
        bars = "".join(
            f"<button class=\"bar\" data-var=\"{esc(name)}\" data-value=\"{esc(value)}\" data-total=\"{count}\" "
            f"title=\"filter {esc(name)} = {esc(value)}\"><span class=\"label\">{esc(value)}</span>"
            f"<span class=\"track\"><span class=\"fill all\" style=\"width:{100 * count / most:.1f}%\"></span>"
            f"<span class=\"fill shown\" style=\"width:{100 * count / most:.1f}%\"></span></span>"
            f"<span class=\"n\">{count}</span></button>"
            for value, count in sorted(counter.items(), key=lambda kv: _sort_key(kv[0]))
        )
        charts.append(f"<div class=\"chart\" data-var=\"{esc(name)}\"><h3>{esc(name)}</h3>{bars}</div>")
    return "<div class=\"charts\">" + "".join(charts) + "</div>"


def _filters(rows: Sequence[Mapping[str, Any]], variables: list[str]) -> str:
    selects = []
    for name in variables:
        values = sorted({_text(r.get(name)) for r in rows if r.get(name) is not None}, key=_sort_key)
        options = "".join(f"<option value=\"{esc(v)}\">{esc(v)}</option>" for v in values)
        selects.append(f"<label>{esc(name)} <select data-var=\"{esc(name)}\"><option value=\"\">all</option>"
                       f"{options}</select></label>")
    return ("<div class=\"filters\"><label>id <input type=\"search\" id=\"filter-text\" placeholder=\"part of an id\">"
            f"</label>{''.join(selects)}<button id=\"filter-reset\" type=\"button\">reset</button>"
            f"<span id=\"shown-count\" class=\"shown-count\">{len(rows)} of {len(rows)} trials</span></div>")


def _table(rows: Sequence[Mapping[str, Any]], pages: Mapping[str, Mapping[str, Any]], variables: list[str]) -> str:
    head = ["", "trial", *variables, "frames", "seconds", "onset", "max liquid"]
    kinds = ["none", "text", *("num" if _numeric(rows, v) else "text" for v in variables), "num", "num", "num", "num"]
    ths = "".join(f"<th data-sort=\"{k}\"><button type=\"button\">{esc(h)}</button></th>" if k != "none"
                  else "<th></th>" for h, k in zip(head, kinds, strict=True))
    body = "".join(_row(r, pages[str(r["trial_id"])], variables) for r in rows)
    return f"<table id=\"trials\" class=\"trials\"><thead><tr>{ths}</tr></thead><tbody>{body}</tbody></table>"


def _row(row: Mapping[str, Any], data: Mapping[str, Any], variables: list[str]) -> str:
    tid = str(row["trial_id"])
    href = f"{TRIALS_DIR}/{esc(tid)}.html"
    width, height = data["size"]
    area = data["area_px"]
    peak = max(area) if area else 0
    times = data["time_s"]
    attrs = " ".join(f"data-{esc(v)}=\"{esc(_text(row.get(v)))}\"" for v in variables if row.get(v) is not None)
    cells = [
        f"<td class=\"thumb\"><a href=\"{href}\"><img src=\"{TRIALS_DIR}/{esc(tid)}/{esc(data['thumb'])}\" "
        f"alt=\"{esc(tid)}\"></a></td>",
        f"<td class=\"id\"><a href=\"{href}\">{esc(tid)}</a><div class=\"domain\">{esc(row.get('domain'))}</div></td>",
        *(f"<td>{esc(row.get(v))}</td>" for v in variables),
        f"<td class=\"num\">{data['frames']}</td>",
        f"<td class=\"num\">{(times[-1] if times else 0):.1f}</td>",
        f"<td class=\"num\">{esc(data['onset_frame'])}</td>",
        f"<td class=\"num\" data-value=\"{peak}\">{100 * peak / (width * height):.1f} %</td>",
    ]
    return f"<tr data-trial-id=\"{esc(tid)}\" {attrs}>{''.join(cells)}</tr>"


def _numeric(rows: Sequence[Mapping[str, Any]], name: str) -> bool:
    values = [r.get(name) for r in rows if r.get(name) is not None]
    return bool(values) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _text(value: object) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def _sort_key(text: str) -> tuple[int, float, str]:
    try:
        return (0, float(text), "")
    except ValueError:
        return (1, 0.0, text)
