"""``uwlpd synth ...``: synthetic robot trials, calibration recordings, simulated renders, previews."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TypeVar

import click

from uwlpd.cli.common import UserError, handle_errors, progress_over
from uwlpd.synth.scene import Phenomena
from uwlpd.synth.writers import WRITERS

T = TypeVar("T")

FORMAT_CHOICE = click.Choice(list(WRITERS))
PHENOMENA = tuple(Phenomena.model_fields)

phenomena_option = click.option(
    "--phenomena",
    "phenomena",
    multiple=True,
    type=click.Choice(PHENOMENA),
    help="Switch on exactly these phenomena (repeat the option); default: late_onset, noise.",
)


def _phenomena(names: tuple[str, ...], none: bool) -> Phenomena:
    if none:
        return Phenomena.from_names([])
    return Phenomena.from_names(list(names)) if names else Phenomena()


@click.group("synth")
def synth() -> None:
    """Synthetic raw captures with known truth (for tests, demos and benchmarks)."""


@synth.command("robot")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--trials", type=click.IntRange(min=1), default=1, show_default=True, help="Number of trials.")
@click.option(
    "--format", "fmt", type=FORMAT_CHOICE, default="mcap", show_default=True, help="Recording format."
)
@click.option(
    "--frames", type=click.IntRange(min=2), default=450, show_default=True, help="Frames per stream (30 Hz)."
)
@click.option(
    "--scale",
    type=click.FloatRange(0.05, 2.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Image size factor (1 = 640x480 color, 640x512 thermal).",
)
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of the trial set."
)
@click.option(
    "--targets",
    type=click.Choice(["training", "unseen", "all"]),
    default="training",
    show_default=True,
    help="Targets to draw: the paper's training targets, the four it holds out for testing "
    "(blue_bowl, tan_bowl, gold_mug, teal_mug), or both.",
)
@phenomena_option
@click.option("--no-phenomena", is_flag=True, help="Switch every phenomenon off.")
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=min(os.cpu_count() or 1, 4),
    show_default="this machine's cores, at most 4",
    help="Processes that render frames (the output does not depend on it).",
)
@click.option("--overwrite", is_flag=True, help="Replace trial directories that exist.")
@handle_errors
def robot(
    out: Path,
    trials: int,
    fmt: str,
    frames: int,
    scale: float,
    seed: int,
    targets: str,
    phenomena: tuple[str, ...],
    no_phenomena: bool,
    workers: int,
    overwrite: bool,
) -> None:
    """Write TRIALS synthetic robot trials (recording + trial.yaml + truth.npz) under OUT."""
    from uwlpd.synth import random_trial_params, write_robot_trial

    ph = _phenomena(phenomena, no_phenomena)
    params = [random_trial_params(i, seed, targets, frames=frames, scale=scale, phenomena=ph) for i in range(trials)]
    for p in progress_over(params, "synth robot", "trial"):
        path = write_robot_trial(out, p, fmt, overwrite=overwrite, workers=workers)
        click.echo(str(path))


@synth.command("calibration")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--format", "fmt", type=FORMAT_CHOICE, default="mcap", show_default=True, help="Recording format."
)
@click.option("--board", "board", default="9x6", show_default=True, help="Inner corners, COLSxROWS.")
@click.option(
    "--square-m", type=click.FloatRange(0.005, 0.2), default=0.03, show_default=True, help="Square side, m."
)
@click.option("--poses", type=click.IntRange(min=1), default=10, show_default=True, help="Board poses.")
@click.option(
    "--scale",
    type=click.FloatRange(0.05, 2.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Image size factor.",
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--no-depth", is_flag=True, help="Record color and thermal only (a rig without a depth camera).")
@click.option(
    "--thermal-k1", type=click.FloatRange(-0.6, 0.3), default=0.0, show_default=True,
    help="Radial distortion of the thermal lens (barrel: negative, e.g. -0.3); its CameraInfo carries it.",
)
@click.option(
    "--id", "recording_id", default="synth-calib", show_default=True, help="Recording directory name."
)
@click.option("--overwrite", is_flag=True, help="Replace the recording if it exists.")
@handle_errors
def calibration(
    out: Path,
    fmt: str,
    board: str,
    square_m: float,
    poses: int,
    scale: float,
    seed: int,
    no_depth: bool,
    thermal_k1: float,
    recording_id: str,
    overwrite: bool,
) -> None:
    """Write a checkerboard calibration recording under OUT."""
    from uwlpd.synth import BoardRecordingParams, write_calibration_recording

    try:
        cols, rows = (int(v) for v in board.lower().split("x"))
    except ValueError:
        raise UserError(f"--board {board!r} is not COLSxROWS, e.g. 9x6") from None
    params = BoardRecordingParams(
        recording_id=recording_id,
        board={"cols": cols, "rows": rows},
        square_m=square_m,
        poses=poses,
        scale=scale,
        seed=seed,
        depth=not no_depth,
        thermal_k1=thermal_k1,
    )
    click.echo(str(write_calibration_recording(out, params, fmt, overwrite=overwrite)))


@synth.command("sim")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--renders", type=click.IntRange(min=1), default=1, show_default=True, help="Render folders.")
@click.option(
    "--frames", type=click.IntRange(min=1), default=90, show_default=True, help="Frames per render."
)
@click.option("--size", default="400x300", show_default=True, help="Image size WIDTHxHEIGHT.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--overwrite", is_flag=True, help="Replace render folders that exist.")
@handle_errors
def sim(out: Path, renders: int, frames: int, size: str, seed: int, overwrite: bool) -> None:
    """Write simulated render folders (Blender layout) under OUT."""
    from uwlpd.synth import SimRenderParams, random_sim_variables, write_sim_render

    try:
        width, height = (int(v) for v in size.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {size!r} is not WIDTHxHEIGHT, e.g. 400x300") from None
    for i in progress_over(range(renders), "synth sim", "render"):
        params = SimRenderParams(
            variables=random_sim_variables(i, seed), frames=frames, width=width, height=height, seed=seed + i
        )
        click.echo(str(write_sim_render(out, params, overwrite=overwrite)))


@synth.command("preview")
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Trial of the seeded set."
)
@click.option(
    "--trial", "index", type=click.IntRange(min=0), default=0, show_default=True, help="Trial index."
)
@click.option(
    "--frames", type=click.IntRange(min=2), default=450, show_default=True, help="Trial length, frames."
)
@phenomena_option
@handle_errors
def preview(out: Path, seed: int, index: int, frames: int, phenomena: tuple[str, ...]) -> None:
    """Write a PNG contact sheet (color, depth, thermal, true liquid) of one synthetic trial."""
    from uwlpd.synth import random_trial_params
    from uwlpd.viz.synth import write_contact_sheet

    ph = _phenomena(phenomena, False)
    params = random_trial_params(index, seed, frames=frames, phenomena=ph)
    click.echo(str(write_contact_sheet(out, params)))


def register(group: click.Group) -> None:
    """Add ``synth`` to the root command group."""
    group.add_command(synth)
