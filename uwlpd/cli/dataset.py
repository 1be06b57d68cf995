"""Dataset commands: ``info``, ``query``, ``validate``, ``convert``."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors, storage_option_flags
from uwlpd.errors import DatasetExistsError
from uwlpd.store.catalog import Catalog
from uwlpd.store.convert import convert_dataset
from uwlpd.store.dataset import Dataset, open_dataset
from uwlpd.store.frame_table import FrameSelection
from uwlpd.store.validate import validate_dataset

TABLE_COLUMNS = ["trial_id", "domain", "source", "target", "fill", "trajectory", "motion", "collection"]
FRAME_TABLE_COLUMNS = ["trial_id", "frame", "time_ns", "liquid_px", "valid_px", "onset", "dropped_before",
                       "dropped_after"]


def describe(ds: Dataset) -> str:
    """The text ``uwlpd info`` prints: what the dataset is and its counts by variable."""
    info = ds.info
    lines = [
        f"{info.name} {info.version}  ({ds.format}, format {'.'.join(map(str, ds.format_version))})",
        f"  location:     {ds.url}",
        f"  license:      {info.license}",
        f"  trials:       {len(ds.trial_ids)}",
        f"  calibrations: {len(ds.calibration_ids)}",
        f"  color codec:  {ds.color_codec}",
    ]
    if info.description:
        lines.insert(1, f"  {info.description}")
    for domain, counts in ds.counts().items():
        total = sum(next(iter(counts.values())).values()) if counts else 0
        lines.append(f"  {domain} trials by variable ({total}):")
        width = max(len(name) for name in counts)
        for name, values in counts.items():
            shown = ", ".join(f"{value}: {count}" for value, count in values.items())
            lines.append(f"    {name.ljust(width)}  {shown}")
    return "\n".join(lines)


def describe_json(ds: Dataset) -> dict[str, Any]:
    """What ``uwlpd info --json`` prints (the shape is in docs/cli.md)."""
    info = ds.info
    return {
        "name": info.name, "version": info.version, "description": info.description, "license": info.license,
        "url": ds.url, "format": ds.format, "format_version": ".".join(map(str, ds.format_version)),
        "color_codec": str(ds.color_codec),
        "trials": len(ds.trial_ids), "calibrations": len(ds.calibration_ids),
        "trial_ids": list(ds.trial_ids), "calibration_ids": list(ds.calibration_ids), "counts": ds.counts(),
    }


@click.command("info")
@click.argument("dataset")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON object (docs/cli.md) instead of text.")
@storage_option_flags("a remote DATASET")
@handle_errors
def info(dataset: str, as_json: bool, storage_options: dict[str, object]) -> None:
    """Show what DATASET holds: its info and trial counts by variable."""
    with open_dataset(dataset, storage_options=storage_options) as ds:
        click.echo(json.dumps(describe_json(ds), indent=2) if as_json else describe(ds))


@click.command("query")
@click.argument("dataset")
@click.argument("expression")
@click.option("--format", "fmt", type=click.Choice(["table", "ids", "json", "csv", "parquet"]), default="table",
              show_default=True,
              help="Output: an aligned table, one id per line, JSON rows, CSV, or Parquet (parquet needs -o).")
@click.option("--json", "as_json", is_flag=True, help="The same as --format json.")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="Write to this file instead of standard output (required for --format parquet).")
@click.option("--frames", "frames", is_flag=True,
              help="Select frames instead of trials: EXPRESSION over frame fields (liquid_px, valid_px, onset, "
                   "...) and trial variables, e.g. 'liquid_px > 1000 and source == \"mug\"' (docs/query.md).")
@storage_option_flags("a remote DATASET")
@handle_errors
def query(dataset: str, expression: str, fmt: str, as_json: bool, output: str | None, frames: bool,
          storage_options: dict[str, object]) -> None:
    """Print the trials of DATASET that match EXPRESSION, e.g. 'source == "mug" and fill >= 60'.

    CSV and Parquet have one column per catalog field, typed as docs/query.md says, and one row
    per matching trial; --format json prints a JSON array of the matching rows (docs/cli.md).
    With --frames: one row per matching frame (trial_id, frame and the frame fields); --format ids
    prints 'TRIAL_ID FRAME' lines.
    """
    fmt = "json" if as_json else fmt
    if fmt == "parquet" and output is None:
        raise UserError("--format parquet writes a binary file: give it with -o FILE")
    if frames:
        _query_frames(dataset, expression, fmt, output, storage_options)
        return
    with open_dataset(dataset, storage_options=storage_options) as ds:
        selected = ds.catalog.subset(expression)
    _answer(selected, "trial", _query_text, fmt, output)


def _answer(selected: Any, noun: str, text: Callable[[Any, str], str], fmt: str, output: str | None) -> None:
    """A query's answer: Parquet to ``output``, or ``text(selected, fmt)`` to ``output`` or stdout."""
    if fmt == "parquet":
        assert output is not None
        selected.to_parquet(output)
        click.echo(f"wrote {len(selected)} {noun}{'s' if len(selected) != 1 else ''} to {output}", err=True)
        return
    _emit(text(selected, fmt), output)


def _query_text(selected: Catalog, fmt: str) -> str:
    if fmt == "ids":
        return "\n".join(selected.ids)
    if fmt == "json":
        return json.dumps(selected.rows, indent=2)
    if fmt == "csv":
        return selected.to_csv().rstrip("\n")
    rows = selected.rows
    return f"{_table(rows)}\n({len(rows)} trial{'s' if len(rows) != 1 else ''})"


def _query_frames(dataset: str, expression: str, fmt: str, output: str | None,
                  storage_options: dict[str, object]) -> None:
    with open_dataset(dataset, storage_options=storage_options) as ds:
        with ProgressBars(leave=False) as bars:
            table = ds.frame_table(progress=bars)
        selected = table.query(expression)
    _answer(selected, "frame", _frames_text, fmt, output)


def _frames_text(selected: FrameSelection, fmt: str) -> str:
    if fmt == "ids":
        return "\n".join(f"{tid} {frame}" for tid, frame in selected.pairs())
    if fmt == "json":
        return json.dumps(selected.to_rows(), indent=2)
    if fmt == "csv":
        return selected.to_csv().rstrip("\n")
    rows = selected.to_rows()
    shown = [{k: r[k] for k in FRAME_TABLE_COLUMNS} for r in rows]
    return f"{_table(shown, FRAME_TABLE_COLUMNS)}\n({len(rows)} frame{'s' if len(rows) != 1 else ''})"


def _emit(text: str, output: str | None) -> None:
    if output is None:
        if text:
            click.echo(text)
        return
    with open(output, "w", encoding="utf-8", newline="") as f:
        f.write(text + "\n" if text else "")


def _table(rows: Sequence[Mapping[str, object]], wanted: Sequence[str] = TABLE_COLUMNS) -> str:
    columns = [c for c in wanted if any(c in r for r in rows)] or ["trial_id"]
    cells = [[("" if r.get(c) is None else str(r.get(c))) for c in columns] for r in rows]
    widths = [max([len(c), *(len(row[i]) for row in cells)]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)) for row in cells]
    return "\n".join(line.rstrip() for line in lines)


@click.command("validate")
@click.argument("dataset")
@click.option("--deep", is_flag=True, help="Also read and check every chunk of every array.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the report as a JSON object (docs/cli.md); the exit code is the same.")
@storage_option_flags("a remote DATASET")
@handle_errors
def validate(dataset: str, deep: bool, as_json: bool, storage_options: dict[str, object]) -> None:
    """Check DATASET's layout, dtypes, shapes, attributes and committed files; exit 1 listing the problems."""
    report = validate_dataset(dataset, deep=deep, storage_options=storage_options)
    if as_json:
        click.echo(json.dumps({"dataset": dataset, "valid": report.ok, "deep": deep, "trials": report.trials,
                               "calibrations": report.calibrations, "unrecorded": report.unrecorded,
                               "problems": report.problems, "warnings": report.warnings}, indent=2))
        if not report.ok:
            click.get_current_context().exit(1)
        return
    for warning in report.warnings:
        click.echo(f"warning: {warning}", err=True)
    if not report.ok:
        for problem in report.problems:
            click.echo(f"problem: {problem}", err=True)
        raise UserError(f"{dataset} is not valid: {len(report.problems)} problem(s)")
    click.echo(f"{dataset} is valid: {report.trials} trials, {report.calibrations} calibrations")


@click.command("convert")
@click.argument("source")
@click.argument("destination")
@click.option("--format", "fmt", type=click.Choice(["zarr", "hdf5"]), default=None,
              help="Format of DESTINATION (default: from its suffix; .h5/.hdf5 = HDF5).")
@click.option("--color-codec", "color_codec", default=None, metavar="CODEC",
              help="Re-encode color: lossless, jpeg[:QUALITY], jpegxl[:lossless|QUALITY] (default: as SOURCE "
                   "stores it; lossless for HDF5). Everything else is copied unchanged.")
@click.option("--wait", "wait_s", type=click.FloatRange(min=0), default=0.0, show_default=True, metavar="SECONDS",
              help="Wait up to SECONDS for another writer of the dataset to finish (default: fail at once).")
@click.option("--overwrite", is_flag=True,
              help="Replace a local dataset at DESTINATION, once the new one is complete (never anything else).")
@storage_option_flags("a remote SOURCE or DESTINATION")
@handle_errors
def convert(source: str, destination: str, fmt: str | None, color_codec: str | None, wait_s: float,
            overwrite: bool, storage_options: dict[str, object]) -> None:
    """Copy SOURCE into a new dataset DESTINATION (another format, or color re-encoded)."""
    from uwlpd.meta.color_codec import parse_color_codec

    codec = None if color_codec is None else parse_color_codec(color_codec)
    with ProgressBars() as bars:
        try:
            count = convert_dataset(source, destination, format=fmt, progress=bars,
                                     wait_s=wait_s, overwrite=overwrite, color_codec=codec,
                                     storage_options=storage_options)
        except DatasetExistsError as exc:
            hint = "" if overwrite else "; pass --overwrite to replace it"
            raise UserError(f"{exc}{hint}") from exc
    suffix = "" if codec is None else f", color as {codec}"
    click.echo(f"converted {count} trials: {source} -> {destination}{suffix}")


def register(group: click.Group) -> None:
    """Add the commands to the CLI."""
    for command in (info, query, validate, convert):
        group.add_command(command)
