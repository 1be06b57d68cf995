"""``uwlpd demo``: the main job end to end on built-in generated data."""

from __future__ import annotations

import click
from tqdm import tqdm

from uwlpd.cli.common import handle_errors
from uwlpd.cli.dataset import describe
from uwlpd.demo import run_demo
from uwlpd.store.dataset import open_dataset


@click.command("demo")
@click.option("-o", "--out", "out_dir", default="uwlpd-demo", show_default=True,
              type=click.Path(file_okay=False), help="Directory for the demo's outputs.")
@click.option("--seed", default=0, show_default=True, help="Random seed.")
@handle_errors
def demo(out_dir: str, seed: int) -> None:
    """Build a small dataset from generated data, convert it, query it and describe it."""
    robot, sim = 12, 4
    with tqdm(total=robot + sim, desc="write trials", unit="trial", disable=None) as bar:
        result = run_demo(out_dir, robot_trials=robot, sim_trials=sim, seed=seed, progress=bar.update)
    with open_dataset(result.zarr_path) as ds:
        click.echo(describe(ds))
    click.echo(f"\nquery: {result.query}")
    click.echo(f"  {len(result.matches)} matching trials: {', '.join(result.matches) or '(none)'}")
    click.echo("\noutputs:")
    click.echo(f"  Zarr dataset: {result.zarr_path}")
    click.echo(f"  HDF5 copy:    {result.hdf5_path}")
    click.echo(f"try: uwlpd query {result.zarr_path} 'fill >= 60' --format ids")


def register(group: click.Group) -> None:
    """Add the command to the CLI."""
    group.add_command(demo)
