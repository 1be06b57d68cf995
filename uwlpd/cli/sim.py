"""``uwlpd ingest-sim`` (Blender render folders -> dataset) and ``uwlpd precompute flow``."""

from __future__ import annotations

from typing import Any

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors, storage_option_flags


def parse_size(text: str, option: str = "--size") -> tuple[int, int]:
    """``WIDTHxHEIGHT`` -> (width, height); a user error otherwise."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"{option} {text!r} is not WIDTHxHEIGHT, e.g. 400x300") from None
    if width < 1 or height < 1:
        raise UserError(f"{option} {text!r}: width and height must be positive")
    return width, height


@click.command("ingest-sim")
@click.argument("render_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option("-o", "--output", required=True, help="Dataset to create or add to.")
@click.option("--format", "fmt", type=click.Choice(["zarr", "hdf5"]), default=None,
              help="Dataset format (default: from the suffix).")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=30.0, show_default=True,
              help="Frame rate the time stamps are made with (renders carry no clock).")
@click.option("--overwrite", is_flag=True, help="Replace trials already in the dataset.")
@click.option("--resume", "--skip-existing", "resume", is_flag=True,
              help="Skip trials already in the dataset; redo partial ones (as `uwlpd ingest --resume`). "
                   "--skip-existing is the older name.")
@click.option("--wait", "wait_s", type=click.FloatRange(min=0), default=0.0, show_default=True, metavar="SECONDS",
              help="Wait up to SECONDS for another writer of the dataset to finish (default: fail at once).")
@click.option("--color-codec", "color_codec", default=None, metavar="CODEC",
              help="How a new dataset stores color: lossless (default), jpeg[:QUALITY] (95), jpegxl[:lossless|QUALITY] "
                   "(lossless: 90). Depth, thermal and labels stay lossless; labels never depend on it. Zarr only "
                   "for the lossy ones (docs/format.md).")
@storage_option_flags("a remote OUTPUT")
@handle_errors
def ingest_sim(render_dirs: tuple[str, ...], output: str, fmt: str | None, fps: float, overwrite: bool,
               resume: bool, wait_s: float, color_codec: str | None, storage_options: dict[str, Any]) -> None:
    """Convert simulated RENDER_DIRS (Blender layout) into sim trials of a dataset."""
    from uwlpd.errors import IngestError
    from uwlpd.ingest.sim import SimIngestParams
    from uwlpd.ingest.sim import ingest_sim as run

    if overwrite and resume:
        raise UserError("--overwrite and --resume exclude each other")
    from uwlpd.meta.color_codec import parse_color_codec

    if color_codec is not None:
        parse_color_codec(color_codec)  # a malformed spec fails before any folder is read
    params = SimIngestParams(fps=fps, format=fmt, overwrite=overwrite, resume=resume, wait_s=wait_s,
                             color_codec=color_codec)
    with ProgressBars(labels={"ingest": "ingest-sim"}) as bars:
        try:
            report = run(render_dirs, output, params, progress=bars, storage_options=storage_options)
        except IngestError as exc:
            raise UserError(str(exc)) from exc
    click.echo(report.summary())


@click.group("precompute")
def precompute() -> None:
    """Derived data cached in a dataset (``cache/*`` arrays) for faster loading."""


@precompute.command("flow")
@click.argument("dataset")
@click.option("--query", default=None, help='Only trials matching this query, e.g. \'domain == "robot"\'.')
@click.option("--split", default=None, help="Only trials of this split of the dataset's release.")
@click.option("--size", default="400x300", show_default=True,
              help="Working size WIDTHxHEIGHT of the loaders that will read it.")
@click.option("--overwrite", is_flag=True, help="Recompute flow that is already cached.")
@click.option("--wait", "wait_s", type=click.FloatRange(min=0), default=0.0, show_default=True, metavar="SECONDS",
              help="Wait up to SECONDS for another writer of the dataset to finish (default: fail at once).")
@handle_errors
def flow(dataset: str, query: str | None, split: str | None, size: str, overwrite: bool, wait_s: float) -> None:
    """Write cache/flow (T, H, W, 3) float16 sin/cos/magnitude into each trial of DATASET."""
    from uwlpd.loaders.flowcache import precompute_flow
    from uwlpd.training.config import DataSelection

    wh = parse_size(size)
    trial_ids = DataSelection(dataset=dataset, query=query, split=split).trial_ids()
    total = len(trial_ids)
    with ProgressBars() as bars:
        written = precompute_flow(dataset, trial_ids, size=wh, overwrite=overwrite, progress=bars, wait_s=wait_s)
    click.echo(f"{dataset}: cache/flow at {wh[0]}x{wh[1]} written for {len(written)} trial(s), "
               f"{total - len(written)} already current")


def register(group: click.Group) -> None:
    """Add ``ingest-sim`` and ``precompute`` to the CLI."""
    group.add_command(ingest_sim)
    group.add_command(precompute)
