"""The dataset card (``README.md``) of a release: what it holds, how to load it, its limits."""

from __future__ import annotations

from uwlpd import __version__
from uwlpd.meta.version import FORMAT_VERSION
from uwlpd.release.manifest import CROISSANT_NAME, MANIFEST_NAME, TRIALS_TABLE_NAME
from uwlpd.release.summary import LABELLING, LIMITATIONS, USE_CASES, ReleaseSummary, data_collection


def render_card(summary: ReleaseSummary) -> str:
    """The Markdown text of the dataset card."""
    info = summary.info
    sections = [
        _front_matter(summary),
        f"# {info.name} {info.version}\n\n{info.description or 'A UW Liquid Pouring Dataset release.'}",
        _facts(summary),
        _contents(summary),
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


def _front_matter(summary: ReleaseSummary) -> str:
    info = summary.info
    return "\n".join([
        "---", f"pretty_name: {info.name}", f"version: {info.version}", f"license: {info.license.lower()}",
        "tags: [robotics, liquid, pouring, rgb-d, thermal, segmentation]", "---",
    ])


def _facts(summary: ReleaseSummary) -> str:
    info = summary.info
    rows = [
        ("Content version", info.version),
        ("Format", f"uwlpd format {FORMAT_VERSION} ({summary.store_format})"),
        ("Store", f"`{summary.store}`"), ("Built with", f"uwlpd {__version__}"),
        ("License", info.license), ("Homepage", info.homepage or "-"),
        ("Authors", ", ".join(info.authors) or "-"), ("Created", info.created or "-"),
    ]
    return "| | |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


def _contents(summary: ReleaseSummary) -> str:
    by_domain = {d: sum(1 for r in summary.rows if r.get("domain") == d) for d in ("robot", "sim")}
    lines = [
        "## Contents", "",
        f"{len(summary.rows)} trials ({by_domain['robot']} robot, {by_domain['sim']} simulated), "
        f"{summary.frames} frames. Every trial is listed with its variables in `{TRIALS_TABLE_NAME}`.",
    ]
    for domain, variables in summary.counts.items():
        lines += ["", f"### {domain.capitalize()} trials by variable", "", "| variable | values (trials) |",
                  "|---|---|"]
        for name, values in variables.items():
            lines.append(f"| {name} | {', '.join(f'{v}: {c}' for v, c in values.items())} |")
    return "\n".join(lines)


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
