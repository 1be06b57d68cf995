"""``uwlpd schemas``: write or check the JSON Schemas generated from the metadata models."""

from __future__ import annotations

import click

from uwlpd.cli.common import UserError, handle_errors
from uwlpd.meta.schema import stale_schemas, write_schemas


@click.command("schemas")
@click.option("--write", "write_dir", type=click.Path(file_okay=False), help="Write the schemas here.")
@click.option("--check", "check_dir", type=click.Path(file_okay=False),
              help="Exit 1 if the schemas here differ from the models.")
@handle_errors
def schemas(write_dir: str | None, check_dir: str | None) -> None:
    """Generate schemas/*.schema.json from the metadata models, or check they are current."""
    if write_dir is None and check_dir is None:
        raise UserError("give --write DIR or --check DIR")
    if write_dir is not None:
        for path in write_schemas(write_dir):
            click.echo(f"wrote {path}")
    if check_dir is not None:
        stale = stale_schemas(check_dir)
        if stale:
            raise UserError("schemas out of date (run `make schemas`): " + ", ".join(stale))
        click.echo(f"schemas in {check_dir} are current")


def register(group: click.Group) -> None:
    """Add the command to the CLI."""
    group.add_command(schemas)
