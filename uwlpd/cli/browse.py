"""``uwlpd browse``: the static HTML dataset browser."""

from __future__ import annotations

import click

from uwlpd.cli.common import ProgressBars, handle_errors
from uwlpd.meta.base import validate_model
from uwlpd.viz.site import SiteParams, build_site


@click.command("browse")
@click.argument("dataset")
@click.option("-o", "--output", required=True, metavar="SITE",
              help="Folder of the site: new, or a site built before (it is updated in place).")
@click.option("--query", default=None, metavar="EXPR", help="Only the trials this query selects, e.g. 'fill >= 60'.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Processes that draw the trials' pictures.")
@click.option("--tile-width", "tile_width_px", type=click.IntRange(32, 1280), default=SiteParams().tile_width_px,
              show_default=True, help="Width of each view in the player, px.")
@click.option("--image-format", type=click.Choice(["webp", "jpeg"]), default="webp", show_default=True,
              help="Format of the frame strips.")
@handle_errors
def browse(dataset: str, output: str, query: str | None, workers: int, tile_width_px: int, image_format: str) -> None:
    """Write a static HTML browser of DATASET to SITE: open SITE/index.html in any browser, or host it."""
    params: SiteParams = validate_model(SiteParams, {"tile_width_px": tile_width_px, "image_format": image_format},
                                        "site parameters")
    with ProgressBars(labels={"site": "browse"}) as bars:
        report = build_site(dataset, output, query=query, workers=workers, params=params, progress=bars)
    click.echo(f"wrote {report.output / 'index.html'}: {len(report.trials)} trials ({len(report.built)} built, "
               f"{len(report.reused)} unchanged), {len(report.calibrations)} calibrations, "
               f"{report.total_bytes / 1e6:.1f} MB")


def register(group: click.Group) -> None:
    """Add the command to the CLI."""
    group.add_command(browse)
