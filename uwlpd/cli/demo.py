"""``uwlpd demo``: the main job end to end on built-in synthetic data."""

from __future__ import annotations

import click

from uwlpd.cli.common import handle_errors
from uwlpd.cli.dataset import describe
from uwlpd.progress import ProgressEvent
from uwlpd.store.dataset import open_dataset


@click.command("demo")
@click.option("-o", "--out", "out_dir", default="uwlpd-demo", show_default=True,
              type=click.Path(file_okay=False), help="Directory for the demo's outputs.")
@click.option("--trials", default=4, show_default=True, help="Synthetic recordings to make.")
@click.option("--frames", default=60, show_default=True, help="Frames per recording (30 Hz).")
@click.option("--scale", default=0.5, show_default=True, help="Image size (1 = 640x480 color).")
@click.option("--seed", default=0, show_default=True, help="Random seed.")
@click.option("--workers", default=2, show_default=True, help="Ingest worker processes.")
@handle_errors
def demo(out_dir: str, trials: int, frames: int, scale: float, seed: int, workers: int) -> None:
    """Synthesize recordings, calibrate, ingest, query and draw: the whole pipeline."""
    from uwlpd.demo import run_demo

    result = run_demo(out_dir, trials=trials, frames=frames, scale=scale, seed=seed, workers=workers,
                      progress=_say)
    with open_dataset(result.dataset) as ds:
        click.echo("\n" + describe(ds))
    click.echo(f"\nquery: {result.query}")
    click.echo(f"  {len(result.matches)} matching trials: {', '.join(result.matches) or '(none)'}")
    click.echo("\noutputs:")
    click.echo(f"  recordings:   {result.out_dir}/raw/")
    click.echo(f"  calibration:  {result.calibration}")
    click.echo(f"  dataset:      {result.dataset}")
    for image in result.images:
        click.echo(f"  image:        {image}")
    click.echo(f"try: uwlpd query {result.dataset} 'fill >= 60' --format ids")


def _say(event: ProgressEvent) -> None:
    """Each finished stage of the demo as a line on stdout (the demo's report, not a bar)."""
    if event.item is not None:
        click.echo(f"- {event.item}")


def register(group: click.Group) -> None:
    """Add the command to the CLI."""
    group.add_command(demo)
