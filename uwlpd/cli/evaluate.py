"""``uwlpd evaluate``: PR curves (PNG, CSV) and AUC per slack for a run directory or the baseline."""

from __future__ import annotations

import math

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors
from uwlpd.cli.sim import parse_size


def parse_slacks(text: str) -> tuple[int, ...]:
    """``0,1,2,4,8`` -> (0, 1, 2, 4, 8); a user error otherwise."""
    try:
        slacks = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UserError(f"--slack {text!r} is not a comma-separated list of pixels, e.g. 0,1,2,4,8") from None
    if not slacks or min(slacks) < 0:
        raise UserError(f"--slack {text!r}: give one or more slacks >= 0")
    return tuple(sorted(set(slacks)))


@click.command("evaluate")
@click.argument("source")
@click.argument("dataset")
@click.option("-o", "--output", required=True, type=click.Path(file_okay=False),
              help="Directory for pr.png, pr.csv and auc.json.")
@click.option("--query", default=None, help="Evaluate on the trials matching this query.")
@click.option("--split", default=None, help="Evaluate on this split of the dataset's release.")
@click.option("--trial", "trials", multiple=True, help="Evaluate on these trial ids (repeat).")
@click.option("--slack", default="0,1,2,4,8", show_default=True, help="Slacks in pixels.")
@click.option("--size", default=None, help="Evaluation size WIDTHxHEIGHT.  [default: the run's; 400x300]")
@click.option("--step", type=int, default=None, help="Checkpoint to evaluate.  [default: the newest]")
@click.option("--device", default="auto", show_default=True, help="Where the network runs: auto, cpu, cuda or cuda:N.")
@handle_errors
def evaluate(source: str, dataset: str, output: str, query: str | None, split: str | None,
             trials: tuple[str, ...], slack: str, size: str | None, step: int | None, device: str) -> None:
    """Evaluate SOURCE (a run directory, or `baseline`) on DATASET."""
    from uwlpd.training.config import DataSelection
    from uwlpd.training.runner import EvalParams, write_evaluation
    from uwlpd.training.runner import evaluate as run

    params = EvalParams(slacks_px=parse_slacks(slack), size=parse_size(size) if size else None, step=step,
                        device=device)
    data = DataSelection(dataset=dataset, query=query, split=split, trials=trials or None)
    with ProgressBars() as bars:
        result = run(source, data, params, progress=bars)
    paths = write_evaluation(result, output)
    click.echo(f"{result.predictor} on {len(result.trial_ids)} trial(s), {result.frames} frames at "
               f"{result.size[0]}x{result.size[1]}")
    for s, auc in result.auc.items():
        shown = "n/a (no liquid)" if math.isnan(auc) else f"{auc:.4f}"
        click.echo(f"  slack {s:>2} px  AUC {shown}")
    click.echo("wrote " + ", ".join(str(p) for p in paths.values()))


def register(group: click.Group) -> None:
    """Add ``evaluate`` to the CLI."""
    group.add_command(evaluate)
