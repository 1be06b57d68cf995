"""What every CLI command shares: turning library errors into clean messages and exit codes."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import click

from uwlpd.errors import UwlpdError

F = TypeVar("F", bound=Callable[..., Any])


class UserError(click.ClickException):
    """A user-facing error: printed as ``error: ...`` and exit code 1, no traceback."""

    exit_code = 1

    def show(self, file: Any = None) -> None:
        click.echo(f"error: {self.format_message()}", err=True)


def handle_errors(func: F) -> F:
    """Map :class:`UwlpdError` raised by the library to :class:`UserError`."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except UwlpdError as exc:
            raise UserError(str(exc)) from exc

    return wrapper  # type: ignore[return-value]
