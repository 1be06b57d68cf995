"""``uwlpd train``: train a reference network on a dataset selection into a run directory."""

from __future__ import annotations

from typing import Any

import click
from pydantic import ValidationError

from uwlpd.cli.common import UserError, handle_errors
from uwlpd.cli.sim import parse_size

_PARAM_OPTIONS = ("model", "inputs", "fusion", "target", "steps", "pretrain_steps", "batch_size", "lr",
                  "not_liquid_weight", "crop_px", "window", "unroll", "stride", "seed", "workers", "threads",
                  "checkpoint_every", "keep_checkpoints", "log_every", "init_from", "device")


def train_params(options: dict[str, Any]) -> Any:
    """A :class:`~uwlpd.training.TrainParams` from the given (non-None) options; user error if invalid."""
    from uwlpd.meta.base import format_validation_error
    from uwlpd.training.config import TrainParams

    fields = {k: options[k] for k in _PARAM_OPTIONS if options.get(k) is not None}
    if options.get("size"):
        fields["size"] = parse_size(options["size"])
    try:
        return TrainParams(**fields)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, "training parameters")) from None


@click.command("train")
@click.argument("dataset")
@click.option("-o", "--output", "run_dir", required=True, type=click.Path(file_okay=False),
              help="Run directory (run.json, metrics.jsonl, checkpoints/).")
@click.option("--model", type=click.Choice(["fcn", "mf-fcn", "lstm-fcn"]), default=None,
              help="Network.  [default: fcn]")
@click.option("--inputs", default=None, help="rgb, gray, flow, rgb+flow, gray+flow, objects.  [default: gray+flow]")
@click.option("--fusion", type=click.Choice(["early", "late"]), default=None, help="[default: early]")
@click.option("--target", type=click.Choice(["liquid", "liquid_all"]), default=None,
              help="Visible liquid (detection) or all liquid (sim tracking).  [default: liquid]")
@click.option("--query", default=None, help="Train on the trials matching this query.")
@click.option("--split", default=None, help="Train on this split of the dataset's release.")
@click.option("--trial", "trials", multiple=True, help="Train on these trial ids (repeat).")
@click.option("--steps", type=int, default=None, help="Steps on full frames.  [default: 61000, the paper's]")
@click.option("--pretrain-steps", type=int, default=None,
              help="Steps on crops around liquid first.  [default: 61000, the paper's]")
@click.option("--batch-size", type=int, default=None, help="[default: the paper's: 32 fcn, 1 mf-fcn, 5 lstm-fcn]")
@click.option("--lr", type=float, default=None, help="Adam learning rate.  [default: 1e-4]")
@click.option("--not-liquid-weight", type=float, default=None, help="Loss weight of not-liquid pixels. [default: 0.1]")
@click.option("--size", default=None, help="Full-frame size WIDTHxHEIGHT.  [default: 400x300]")
@click.option("--crop", "crop_px", type=int, default=None, help="Pre-training crop side, px.  [default: 160]")
@click.option("--window", type=int, default=None, help="MF-FCN frames per sample.  [default: 32]")
@click.option("--unroll", type=int, default=None, help="LSTM-FCN frames per sample.  [default: 32]")
@click.option("--stride", type=int, default=None, help="Frames between training windows.  [default: 8]")
@click.option("--seed", type=int, default=None, help="[default: 0]")
@click.option("--workers", type=int, default=None, help="DataLoader workers.  [default: 2]")
@click.option("--threads", type=int, default=None, help="Torch CPU threads.  [default: torch's]")
@click.option("--device", default=None,
              help="Where to train: auto (a CUDA GPU when there is one, else the CPU), cpu, cuda or cuda:N.  "
              "[default: auto]")
@click.option("--checkpoint-every", type=int, default=None, help="[default: 1000]")
@click.option("--keep", "keep_checkpoints", type=int, default=None, help="Checkpoints kept, 0 = all. [default: 3]")
@click.option("--log-every", type=int, default=None, help="Steps per metrics line.  [default: 10]")
@click.option("--init", "init_from", default=None, help="Start from the matching weights of this run or checkpoint.")
@click.option("--resume", is_flag=True, help="Continue the run in RUN_DIR from its newest checkpoint.")
@handle_errors
def train(dataset: str, run_dir: str, query: str | None, split: str | None, trials: tuple[str, ...],
          resume: bool, **options: Any) -> None:
    """Train a network on DATASET (the paper's recipe by default) into a run directory."""
    from uwlpd.training.config import DataSelection
    from uwlpd.training.loop import train as run

    params = train_params(options)
    data = DataSelection(dataset=dataset, query=query, split=split, trials=trials or None)
    result = run(data, run_dir, params, resume=resume)
    if result.step == result.start_step:
        click.echo(f"{run_dir}: already trained to step {result.step}; raise --steps to train longer")
        return
    loss = "n/a" if result.loss is None else f"{result.loss:.4f}"
    click.echo(f"{run_dir}: steps {result.start_step} -> {result.step} in {result.seconds:.1f} s, "
               f"last loss {loss}")


def register(group: click.Group) -> None:
    """Add ``train`` to the CLI."""
    group.add_command(train)
