"""Entry point of the ``uwlpd`` command: the root group and the command modules it loads."""

from __future__ import annotations

import importlib

import click

from uwlpd import __version__
from uwlpd.cli.common import configure_logging

# Command modules, each exposing ``register(group)``. Kept as a plain list so adding a command
# group is one line here and one module beside this file.
COMMAND_MODULES = [
    "uwlpd.cli.calibrate",
    "uwlpd.cli.dataset",
    "uwlpd.cli.demo",
    "uwlpd.cli.ingest",
    "uwlpd.cli.schemas",
    "uwlpd.cli.synth",
    "uwlpd.cli.release",
    "uwlpd.cli.sim",
    "uwlpd.cli.train",
    "uwlpd.cli.evaluate",
    "uwlpd.cli.export",
]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="uwlpd")
@click.option("-v", "--verbose", count=True, help="Log more on stderr: -v what is done, -vv debug detail.")
@click.option("-q", "--quiet", is_flag=True, help="Only errors on stderr: no progress bars, warnings or log lines.")
def cli(verbose: int, quiet: bool) -> None:
    """uwlpd: the UW Liquid Pouring Dataset toolkit (RGB-D + thermal)."""
    configure_logging(verbose, quiet)


def _load_commands() -> None:
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(cli)


_load_commands()


def main() -> None:
    """Run the CLI."""
    cli()
