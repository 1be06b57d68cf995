"""The dataset card (``README.md``) of a release: what it holds, how to load it, its limits."""

from __future__ import annotations

from typing import Any

import yaml

from uwlpd import __version__
from uwlpd.meta.version import FORMAT_VERSION
from uwlpd.release.manifest import (
    CROISSANT_NAME,
    FRAMES_TABLE_NAME,
    MANIFEST_NAME,
    SPLITS_TABLE_NAME,
    TRIALS_PARQUET_NAME,
    TRIALS_TABLE_NAME,
)
from uwlpd.release.summary import LABELLING, LIMITATIONS, USE_CASES, ReleaseSummary, data_collection


def render_card(summary: ReleaseSummary) -> str:
    """The Markdown text of the dataset card."""
    info = summary.info
    sections = [
        _front_matter(summary),
        f"# {info.name} {info.version}\n\n{info.description or 'A UW Liquid Pouring Dataset release.'}",
        _facts(summary),
        _contents(summary),
        *([_browse(summary.site)] if summary.site else []),
        _splits(summary),
        _loading(summary),
        "## Data collection\n\n" + data_collection(summary.rows),
        _labelling(summary),
        "## Uses and limitations\n\n" + "\n".join(f"- {u}" for u in USE_CASES) + "\n\nLimitations:\n\n"
        + "\n".join(f"- {lim}" for lim in LIMITATIONS),
    ]
    if summary.changes:
        sections.append("## Changes since the parent release\n\n```\n" + "\n".join(summary.changes) + "\n```")
    citation = f"```\n{info.citation}\n```" if info.citation else "No citation given."
    sections.append(f"## Citation\n\n{citation}")
    sections.append(f"## License\n\n{info.license}")
    return "\n\n".join(sections) + "\n"


HUB_SPLIT = "full"
"""The one Hugging Face split of each table config: the whole table (the release's own splits are
subsets of trials, listed in the ``splits`` config)."""

TAGS = ["robotics", "liquid", "pouring", "rgb-d", "thermal", "segmentation"]

_SIZE_CATEGORIES = [(1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"), (1_000_000, "100K<n<1M"),
                    (10_000_000, "1M<n<10M"), (100_000_000, "10M<n<100M"), (1_000_000_000, "100M<n<1B")]


def size_category(frames: int) -> str:
    """The Hugging Face ``size_categories`` value for a dataset of ``frames`` frames (its samples).

    >>> size_category(999), size_category(1000), size_category(4_554_900)
    ('n<1K', '1K<n<10K', '1M<n<10M')
    """
    return next((name for limit, name in _SIZE_CATEGORIES if frames < limit), "n>1B")


def hub_configs(summary: ReleaseSummary) -> list[dict[str, Any]]:
    """The card's ``configs``: one per Parquet table, each a single split :data:`HUB_SPLIT`;
    ``trials`` is the default. ``splits`` is left out of a release without splits (its table is empty)."""
    tables = {"trials": TRIALS_PARQUET_NAME, "frames": FRAMES_TABLE_NAME}
    if summary.split_rows:
        tables["splits"] = SPLITS_TABLE_NAME
    configs: list[dict[str, Any]] = []
    for name, path in tables.items():
        config: dict[str, Any] = {"config_name": name, "data_files": [{"split": HUB_SPLIT, "path": path}]}
        if name == "trials":
            config["default"] = True
        configs.append(config)
    return configs


def front_matter(summary: ReleaseSummary) -> dict[str, Any]:
    """The card's YAML metadata (Hugging Face dataset card fields)."""
    info = summary.info
    return {
        "pretty_name": info.name, "version": info.version, "license": info.license.lower(),
        "task_categories": ["image-segmentation"], "size_categories": [size_category(summary.frames)],
        "tags": TAGS, "configs": hub_configs(summary),
    }


def _front_matter(summary: ReleaseSummary) -> str:
    text = yaml.safe_dump(front_matter(summary), sort_keys=False, allow_unicode=True, width=1000)
    return f"---\n{text}---"


def _facts(summary: ReleaseSummary) -> str:
    info = summary.info
    rows = [
        ("Content version", info.version),
        ("Format", f"uwlpd format {FORMAT_VERSION} ({summary.store_format})"),
        ("Store", f"`{summary.store}`"), ("Built with", f"uwlpd {__version__}"),
        ("License", info.license), ("Homepage", info.homepage or "-"),
        ("Authors", ", ".join(info.authors) or "-"), ("Created", info.created or "-"),
    ]
    if summary.site:
        rows.insert(3, ("Browse", f"[{summary.site}]({summary.site})"))
    return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


def _contents(summary: ReleaseSummary) -> str:
    by_domain = {d: sum(1 for r in summary.rows if r.get("domain") == d) for d in ("robot", "sim")}
    lines = [
        "## Contents", "",
        f"{len(summary.rows)} trials ({by_domain['robot']} robot, {by_domain['sim']} simulated), "
        f"{summary.frames} frames. Every trial is listed with its variables in `{TRIALS_TABLE_NAME}` "
        f"(typed: `{TRIALS_PARQUET_NAME}`), every frame with its frame index fields in `{FRAMES_TABLE_NAME}`, "
        f"and the trials of each split in `{SPLITS_TABLE_NAME}`.",
    ]
    for domain, variables in summary.counts.items():
        lines += ["", f"### {domain.capitalize()} trials by variable", "", "| variable | values (trials) |",
                  "|---|---|"]
        for name, values in variables.items():
            lines.append(f"| {name} | {', '.join(f'{v}: {c}' for v, c in values.items())} |")
    return "\n".join(lines)


def _browse(site: str) -> str:
    return "\n".join([
        "## Browse the trials", "",
        f"Open [{site}]({site}) in a web browser, from a download or where the release is hosted: a trial "
        "table to sort and filter, and for every trial a player of its color frames with the liquid mask, "
        "depth and registered thermal, its liquid area over time and its sync quality. The pages are static "
        "and need no server or network.",
    ])


def _splits(summary: ReleaseSummary) -> str:
    if not summary.splits:
        return "## Splits\n\nThis release defines no splits."
    lines = ["## Splits", "", "Splits are named queries over the trial catalog (`docs/query.md`).", "",
             "| split | query | trials |", "|---|---|---|"]
    lines += [f"| {n} | `{s.query}` | {s.trials} |" for n, s in summary.splits.items()]
    return "\n".join(lines)


def _loading(summary: ReleaseSummary) -> str:
    split = next(iter(summary.splits), "test")
    return "\n".join([
        "## How to load", "",
        "```python", "import uwlpd", "from uwlpd.release import split_trial_ids", "",
        f'ds = uwlpd.open_dataset("RELEASE/{summary.store}")  # or "s3://bucket/prefix/{summary.store}"',
        f'ids = split_trial_ids("RELEASE", "{split}")',
        "trial = ds.trials[ids[0]]", "frames = trial.color[0:32]      # (32, H, W, 3) uint8 RGB",
        "liquid = trial.labels.liquid[0:32]", "```", "",
        "The tables load with Hugging Face `datasets` (configs "
        + ", ".join(f"`{c['config_name']}`" for c in hub_configs(summary))
        + f"; `trials` is the default; each has one split, `{HUB_SPLIT}`; the images stay in the store):", "",
        "```python", "from datasets import load_dataset", "",
        f'frames = load_dataset("RELEASE", "frames", split="{HUB_SPLIT}")  # one row per frame',
        *([f'members = load_dataset("RELEASE", "splits", split="{HUB_SPLIT}")  # split, trial_id']
          if summary.split_rows else []),
        "```", "",
        "Check a download with `uwlpd release verify RELEASE` (every file's sha256 is in "
        f"`{MANIFEST_NAME}`); "
        f"`{CROISSANT_NAME}` describes the release in Croissant 1.0 JSON-LD.",
    ])


def _labelling(summary: ReleaseSummary) -> str:
    lines = ["## Automatic thermal labelling", "", LABELLING]
    if summary.steps:
        lines += ["", "Steps applied: " + ", ".join(f"`{s}`" for s in summary.steps) + "."]
    if summary.labelling:
        lines += ["", "| parameter | values used |", "|---|---|"]
        lines += [f"| {k} | {', '.join(str(v) for v in vs)} |" for k, vs in sorted(summary.labelling.items())]
    else:
        lines += ["", "No trial of this release records ground-truth parameters in its provenance."]
    return "\n".join(lines)
