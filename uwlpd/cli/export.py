"""Export commands: ``uwlpd export rerun``."""

from __future__ import annotations

import click

from uwlpd.cli.common import ProgressBars, handle_errors


@click.group("export")
def export() -> None:
    """Write a trial in another tool's format."""


@export.command("rerun")
@click.argument("dataset")
@click.argument("trial_id", metavar="TRIAL")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The .rrd to write (replaced if it exists); open it with `rerun FILE`.")
@click.option("--every", type=click.IntRange(min=1), default=1, show_default=True, metavar="N",
              help="Write every N-th frame (smaller files); frames keep their index and time.")
@click.option("--jpeg-quality", type=click.IntRange(1, 100), default=None, metavar="Q",
              help="Store color as JPEG of quality Q (smaller files; default: lossless RGB).")
@handle_errors
def rerun(dataset: str, trial_id: str, output: str, every: int, jpeg_quality: int | None) -> None:
    """Write TRIAL of DATASET as a rerun recording: color, depth point cloud, thermal, liquid mask."""
    from uwlpd.store.dataset import open_dataset
    from uwlpd.viz.rerun_export import export_rerun

    with open_dataset(dataset) as ds, ProgressBars() as bars:
        result = export_rerun(ds, trial_id, output, every=every, jpeg_quality=jpeg_quality, progress=bars)
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    click.echo(f"wrote {result.frames} frames of {trial_id} to {result.path} ({', '.join(result.entities)})")


def register(group: click.Group) -> None:
    """Add the commands to the CLI."""
    group.add_command(export)
