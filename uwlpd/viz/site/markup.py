"""HTML building blocks of the site: escaping, the page frame, tables, embedded JSON data.

Every page links only to files inside the site, by relative paths, and carries its data in a
``<script type="application/json">`` block (a browser opening the site from ``file://`` may not
``fetch`` local files, so nothing is fetched).
"""

from __future__ import annotations

import html
import json
from collections.abc import Iterable, Mapping
from typing import Any

from uwlpd import __version__

DATA_ID = "site-data"
"""Id of the ``<script type="application/json">`` holding a page's data."""


def esc(value: object) -> str:
    """``value`` as text, escaped for HTML (``None`` as an en dash)."""
    return "–" if value is None else html.escape(str(value), quote=True)


def embed_json(data: Any) -> str:
    """JSON for a ``<script>`` block: ``<``, ``>`` and ``&`` escaped, so no text closes the block."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def page(title: str, body: str, *, kind: str, root: str, data: Any = None) -> str:
    """A whole HTML page.

    Args:
        title: the ``<title>``. body: the inner HTML of ``<main>``. kind: ``data-page`` of
            ``<body>`` (``index``, ``trial``, ``calibration``), which the script reads.
        root: relative path from the page to the site root (``""`` or ``"../"``).
        data: the page's data, embedded as JSON.
    """
    script_data = f'<script type="application/json" id="{DATA_ID}">{embed_json(data)}</script>\n' if data else ""
    return (
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
        f"<title>{esc(title)}</title>\n<link rel=\"stylesheet\" href=\"{root}assets/site.css\">\n</head>\n"
        f"<body data-page=\"{kind}\">\n<main>\n{body}\n</main>\n"
        f"<footer>Built with uwlpd {esc(__version__)}. A static page: no server, no network.</footer>\n"
        f"{script_data}<script src=\"{root}assets/site.js\"></script>\n</body>\n</html>\n"
    )


def facts(rows: Iterable[tuple[str, object]], cls: str = "facts") -> str:
    """A two-column table of ``(name, value)``; values are escaped."""
    body = "".join(f"<tr><th>{esc(k)}</th><td>{esc(v)}</td></tr>" for k, v in rows)
    return f'<table class="{cls}"><tbody>{body}</tbody></table>'


def facts_html(rows: Iterable[tuple[str, str]], cls: str = "facts") -> str:
    """Like :func:`facts` for values that are HTML already."""
    body = "".join(f"<tr><th>{esc(k)}</th><td>{v}</td></tr>" for k, v in rows)
    return f'<table class="{cls}"><tbody>{body}</tbody></table>'


def mapping_rows(values: Mapping[str, Any] | None) -> list[tuple[str, object]]:
    """``(key, value)`` rows of a mapping, sorted, ``None`` values kept as dashes."""
    return sorted((values or {}).items())


def section(title: str, inner: str, cls: str = "") -> str:
    """A titled ``<section>``."""
    extra = f' class="{cls}"' if cls else ""
    return f"<section{extra}><h2>{esc(title)}</h2>\n{inner}\n</section>"
