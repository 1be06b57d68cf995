"""What every CLI command shares: turning library errors into clean messages and exit codes."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import click

from uwlpd.errors import ParamsError, UwlpdError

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
        except ParamsError as exc:
            raise UserError(params_message(exc)) from exc
        except UwlpdError as exc:
            raise UserError(str(exc)) from exc

    return wrapper  # type: ignore[return-value]


def option_flag(name: str) -> str | None:
    """The flag of the running command's option whose parameter is ``name`` (``crop_px`` -> ``--crop``)."""
    ctx = click.get_current_context(silent=True)
    for param in ctx.command.params if ctx is not None else ():
        if param.name == name and isinstance(param, click.Option):
            return max(param.opts, key=len)
    return None


def params_message(exc: ParamsError) -> str:
    """A :class:`ParamsError`'s message with each field named by its command-line flag where it has one."""
    from uwlpd.meta.base import format_problems

    if not exc.problems:
        return str(exc)
    named = []
    for loc, msg in exc.problems:
        head, _, rest = loc.partition(".")
        flag = option_flag(head) if head else None
        named.append((f"{flag} ({rest})" if flag and rest else flag or loc, msg))
    return format_problems(exc.what, named)

