"""Conversion commands: ``ingest``, ``show``."""

from __future__ import annotations

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors, storage_option_flags
from uwlpd.errors import IngestError
from uwlpd.recordings.compressed import DEFAULT_MAX_IMAGE_PIXELS


@click.command("ingest")
@click.argument("recordings", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("--calibration", "calibration", required=True, type=click.Path(exists=True, dir_okay=False),
              help="calib.json from `uwlpd calibrate`.")
@click.option("-o", "--output", required=True, help="Dataset to create or add to.")
@click.option("--format", "fmt", type=click.Choice(["zarr", "hdf5"]), default=None,
              help="Dataset format (default: from the suffix).")
@click.option("--workers", type=int, default=1, show_default=True, help="Local worker processes.")
@click.option("--scheduler", default=None, help="Dask distributed scheduler address (tcp://host:port).")
@click.option("--keep-going", is_flag=True, help="Go on with the other recordings when one fails.")
@click.option("--resume", is_flag=True, help="Skip trials already in the dataset; redo partial ones.")
@click.option("--overwrite", is_flag=True, help="Replace trials that are already in the dataset.")
@click.option("--color-topic", default=None, help="Color image topic (default: found by message type and encoding).")
@click.option("--depth-topic", default=None, help="Depth image topic.")
@click.option("--thermal-topic", default=None, help="Thermal image topic.")
@click.option("--thermal-radiometry", "radiometry", default=None, metavar="PROFILE",
              help="How thermal counts map to temperature, for every recording (overrides trial.yaml's "
                   "thermal_radiometry; default centikelvin): centikelvin, decikelvin, optris-ros, relative "
                   "or linear:SCALE_K_PER_COUNT,OFFSET_K.")
@click.option("--max-image-pixels", type=click.IntRange(min=1), default=DEFAULT_MAX_IMAGE_PIXELS, show_default=True,
              help="Decoded-size limit of compressed images, px: a larger one (by its header) is refused before it "
                   "is decoded. Raise it for trusted recordings of bigger cameras.")
@click.option("--color-codec", "color_codec", default=None, metavar="CODEC",
              help="How a new dataset stores color: lossless (default), jpeg[:QUALITY] (95), jpegxl[:lossless|QUALITY] "
                   "(lossless: 90). Depth, thermal and labels stay lossless; labels never depend on it. Zarr only "
                   "for the lossy ones (docs/format.md).")
@click.option("--wait", "wait_s", type=click.FloatRange(min=0), default=0.0, show_default=True, metavar="SECONDS",
              help="Wait up to SECONDS for another writer of the dataset to finish (default: fail at once).")
@storage_option_flags("a remote OUTPUT (also given to every worker)")
@handle_errors
def ingest(recordings: tuple[str, ...], calibration: str, output: str, fmt: str | None, workers: int,
           scheduler: str | None, keep_going: bool, resume: bool, overwrite: bool, color_topic: str | None,
           depth_topic: str | None, thermal_topic: str | None, radiometry: str | None,
           max_image_pixels: int, color_codec: str | None, wait_s: float, storage_options: dict[str, object]) -> None:
    """Convert RECORDINGS (MCAP, ROS 1 bags, folder captures) into a labelled dataset."""
    from uwlpd.ingest.batch import IngestOptions
    from uwlpd.ingest.batch import ingest as run
    from uwlpd.meta.color_codec import parse_color_codec
    from uwlpd.meta.radiometry import parse_radiometry

    options = IngestOptions(format=fmt, workers=workers, scheduler=scheduler, keep_going=keep_going,
                            resume=resume, overwrite=overwrite, wait_s=wait_s,
                            topics={"color": color_topic, "depth": depth_topic, "thermal": thermal_topic},
                            thermal_radiometry=None if radiometry is None else parse_radiometry(radiometry),
                            max_image_pixels=max_image_pixels, storage_options=storage_options,
                            color_codec=None if color_codec is None else parse_color_codec(color_codec))
    with ProgressBars() as bars:
        try:
            report = run(recordings, calibration, output, options, progress=bars)
        except IngestError as exc:
            raise UserError(str(exc)) from exc
    click.echo(report.summary())


@click.command("show")
@click.argument("dataset")
@click.argument("trial_id")
@click.option("--frame", type=int, default=-1, show_default=True,
              help="Frame index, 0..T-1 (negative: from the end, -T..-1).")
@click.option("-o", "--output", default=None, type=click.Path(dir_okay=False),
              help="PNG to write (default <trial>-<frame>.png).")
@storage_option_flags("a remote DATASET")
@handle_errors
def show(dataset: str, trial_id: str, frame: int, output: str | None, storage_options: dict[str, object]) -> None:
    """Write a PNG of one frame: color with the liquid mask, depth, registered thermal."""
    from uwlpd.store.dataset import open_dataset
    from uwlpd.viz.trial import write_trial_frame

    with open_dataset(dataset, storage_options=storage_options) as ds:
        path = write_trial_frame(ds, ds.trials[trial_id], frame, output)
    click.echo(f"wrote {path}")


def register(group: click.Group) -> None:
    """Add the commands to the CLI."""
    for command in (ingest, show):
        group.add_command(command)
