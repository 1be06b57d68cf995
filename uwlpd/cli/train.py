"""``uwlpd train``: train a reference network on a dataset selection into a run directory."""

from __future__ import annotations

import logging
import shlex
from typing import Any

import click

from uwlpd.cli.common import ProgressBars, UserError, handle_errors, option_flag
from uwlpd.cli.sim import parse_size

_PARAM_OPTIONS = ("model", "inputs", "fusion", "target", "steps", "pretrain_steps", "batch_size", "lr",
                  "not_liquid_weight", "crop_px", "window", "unroll", "stride", "seed", "workers", "threads",
                  "checkpoint_every", "keep_checkpoints", "log_every", "init_from", "device", "ignore_invalid")
"""Options that set :class:`~uwlpd.training.TrainParams` fields, by their flat names
(:meth:`~uwlpd.training.TrainParams.flat`; the loader's are moved into ``loader``)."""


def quiet() -> bool:
    """Whether ``-q`` was given (the ``uwlpd`` logger shows errors only)."""
    return logging.getLogger("uwlpd").getEffectiveLevel() >= logging.ERROR


def log_progress_lines(bar: bool) -> None:
    """Let the training loop's progress lines (INFO) through to the CLI's log on stderr where no bar
    is drawn (stderr is not a terminal), and hold them back where one is (never both); ``-q``: neither."""
    if not quiet():
        logging.getLogger("uwlpd.training.loop").setLevel(logging.WARNING if bar else logging.INFO)


def _given(options: dict[str, Any]) -> dict[str, Any]:
    """The parameter fields the user typed (non-None options), ``size`` parsed."""
    fields = {k: options[k] for k in _PARAM_OPTIONS if options.get(k) is not None}
    if options.get("size"):
        fields["size"] = parse_size(options["size"])
    return fields


def train_params(options: dict[str, Any], base: dict[str, Any] | None = None) -> Any:
    """A :class:`~uwlpd.training.TrainParams` from ``base`` updated with the given (non-None) options.

    Raises:
        ParamsError: the parameters are invalid.
    """
    from uwlpd.errors import ParamsError
    from uwlpd.meta.base import format_problems
    from uwlpd.training.config import TrainParams

    try:
        return TrainParams(**{**(base or {}), **_given(options)})
    except ParamsError as exc:  # name the loader's fields by their options (--size, not loader.size)
        problems = tuple((_option_of(loc), msg) for loc, msg in exc.problems)
        raise ParamsError(format_problems(exc.what, problems), exc.what, problems) from None


def _option_of(loc: str) -> str:
    """``loader.size`` -> ``size``, ``loader.label`` -> ``target`` (the option that sets it), ``loader`` -> ``""``."""
    head, _, rest = loc.partition(".")
    if head != "loader":
        return loc
    if not rest:  # a check across the loader's fields reads as its own sentence
        return ""
    field, _, tail = rest.partition(".")
    option = "target" if field == "label" else field
    return f"{option}.{tail}" if tail else option


def _flag(name: str) -> str:
    return option_flag(name) or name


def resumed_run(run_dir: str, dataset: str | None, selection: dict[str, Any], options: dict[str, Any]) -> Any:
    """The stored run of ``run_dir`` with the options typed on the command line applied.

    Only :data:`~uwlpd.training.config.RESUMABLE_CHANGES` may differ from the stored run; any other
    option typed with a different value, or another dataset or selection, is an error naming it.

    Returns:
        (DataSelection, TrainParams) to resume with.

    Raises:
        UserError: no run there, or a changed option that a resumed run may not change.
    """
    from uwlpd.training.config import RESUMABLE_CHANGES
    from uwlpd.training.rundir import RunDir

    stored = RunDir(run_dir).read_info()
    old = stored.params.flat()
    changed = [k for k, v in _given(options).items()
               if k not in RESUMABLE_CHANGES and _normal(v) != _normal(old[k])]
    data = stored.data.model_dump()
    typed = {"dataset": dataset, **selection}
    changed += [k for k, v in typed.items() if v is not None and _normal(v) != _normal(data[k])]
    if changed:
        detail = "; ".join(f"{_flag(k) if k != 'dataset' else 'DATASET'} {_shown(data.get(k, old.get(k)))} "
                           f"-> {_shown(typed.get(k, _given(options).get(k)))}" for k in changed)
        allowed = ", ".join(sorted(_flag(k) for k in RESUMABLE_CHANGES))
        raise UserError(f"--resume: {run_dir} was trained with other options ({detail}); a resumed run may "
                        f"change only {allowed}. Leave the others out (they come from {run_dir}/run.json) "
                        "or train into a new run directory")
    return stored.data, train_params(options, stored.params.model_dump())


def _shown(value: Any) -> str:
    return "(not set)" if value is None else repr(value)


def _normal(value: Any) -> Any:
    """Lists and tuples compare alike (run.json stores tuples as lists)."""
    return list(value) if isinstance(value, list | tuple) else value


@click.command("train")
@click.argument("dataset", required=False)
@click.option("-o", "--output", "run_dir", required=True, type=click.Path(file_okay=False),
              help="Run directory (run.json, metrics.jsonl, checkpoints/).")
@click.option("--model", type=click.Choice(["fcn", "mf-fcn", "lstm-fcn"]), default=None,
              help="Network.  [default: fcn]")
@click.option("--inputs", default=None, help="rgb, gray, flow, rgb+flow, gray+flow, objects.  [default: gray+flow]")
@click.option("--fusion", type=click.Choice(["early", "late"]), default=None, help="[default: early]")
@click.option("--target", type=click.Choice(["liquid", "liquid_all"]), default=None,
              help="Visible liquid (detection) or all liquid (sim tracking).  [default: liquid]")
@click.option("--ignore-invalid", is_flag=True, default=None,
              help="Leave pixels the thermal camera does not see (labels/valid = 0) out of the loss.  "
              "[default: count every pixel, the paper's]")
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
@click.option("--resume", is_flag=True,
              help="Continue the run in RUN_DIR from its newest checkpoint, with the options in its run.json "
              "(DATASET may be left out; only --steps, --checkpoint-every, --keep, --log-every, --workers, "
              "--threads and --device may change).")
@handle_errors
def train(dataset: str | None, run_dir: str, query: str | None, split: str | None, trials: tuple[str, ...],
          resume: bool, **options: Any) -> None:
    """Train a network on DATASET (the paper's recipe by default) into a run directory.

    Ctrl-C (SIGINT) or SIGTERM stops after the step in progress and writes a checkpoint of it;
    `uwlpd train -o RUN_DIR --resume` continues.
    """
    from uwlpd.errors import TrainingInterrupted
    from uwlpd.training.config import DataSelection
    from uwlpd.training.loop import train as run

    selection = {"query": query, "split": split, "trials": trials or None}
    if resume:
        data, params = resumed_run(run_dir, dataset, selection, options)
    elif dataset is None:
        raise click.UsageError("Missing argument 'DATASET' (only --resume takes it from the run directory).")
    else:
        params = train_params(options)
        data = DataSelection(dataset=dataset, **selection)
    bars = ProgressBars(labels={"train": f"train {params.model}"}, postfix=("phase", "loss"))
    log_progress_lines(bars.enabled)
    try:
        with bars:
            result = run(data, run_dir, params, resume=resume, progress=bars)
    except TrainingInterrupted as stop:
        click.echo(f"{stop}\ncontinue with: uwlpd train -o {shlex.quote(run_dir)} --resume", err=True)
        raise SystemExit(130 if stop.signal_name == "SIGINT" else 143) from None
    if result.step == result.start_step:
        click.echo(f"{run_dir}: already trained to step {result.step}; raise --steps to train longer")
        return
    loss = "n/a" if result.loss is None else f"{result.loss:.4f}"
    click.echo(f"{run_dir}: steps {result.start_step} -> {result.step} in {result.seconds:.1f} s, "
               f"last loss {loss}")


def register(group: click.Group) -> None:
    """Add ``train`` to the CLI."""
    group.add_command(train)
