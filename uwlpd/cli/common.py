"""What every CLI command shares: clean messages and exit codes for library errors, the log
level of -q/-v, and progress bars (of the library's progress events) drawn only on a terminal."""

from __future__ import annotations

import functools
import logging
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from types import TracebackType
from typing import Any, TypeVar

import click
from tqdm import tqdm

from uwlpd.errors import ParamsError, UwlpdError
from uwlpd.progress import ProgressEvent, ProgressTask

F = TypeVar("F", bound=Callable[..., Any])
T = TypeVar("T")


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


# --- logging and progress -----------------------------------------------------------------

LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


class _ClickHandler(logging.Handler):
    """Log records as lines on the current standard error (so a test runner's stream is used)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            click.echo(self.format(record), err=True)
        except Exception:  # a closed stream must not break the command
            self.handleError(record)


def configure_logging(verbose: int = 0, quiet: bool = False) -> int:
    """Send the library's log (the ``uwlpd`` logger) to standard error at a level from -v/-q.

    Default warnings; ``-v`` info; ``-vv`` debug; ``-q`` errors only (and no progress bars).
    Calling it again replaces the handler it added before.

    Returns:
        The level set.
    """
    level = logging.ERROR if quiet else {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)
    root = logging.getLogger("uwlpd")
    for handler in [h for h in root.handlers if isinstance(h, _ClickHandler)]:
        root.removeHandler(handler)
    handler = _ClickHandler()
    handler.setFormatter(logging.Formatter(LOG_FORMAT))
    root.addHandler(handler)
    root.setLevel(level)
    return level


def show_progress() -> bool:
    """Whether progress bars may be drawn: standard error is a terminal and ``-q`` was not given."""
    return sys.stderr.isatty() and logging.getLogger("uwlpd").getEffectiveLevel() < logging.ERROR


def progress_over(items: Sequence[T], task: str, unit: str) -> Iterator[T]:
    """``items`` one by one, counted as ``task`` on a :class:`ProgressBars` bar (a loop of the CLI's own)."""
    with ProgressBars() as bars:
        counter = ProgressTask(bars, task, len(items), unit)
        for item in items:
            yield item
            counter.advance()


class ProgressBars:
    """The library's progress events (:mod:`uwlpd.progress`) as tqdm bars on standard error.

    Pass it as a library call's ``progress``. One bar per task name, opened at the task's first
    event and closed when the task is finished, or at the latest when this is closed (use it as
    a context manager). Bars are drawn only when :func:`show_progress` (decided when it is made);
    otherwise every event is dropped. A lock serializes events from several threads.

    Args:
        labels: a bar's label by task name (default: the task name), e.g. ``{"site": "browse"}``.
        postfix: keys of the events' ``info`` shown after the bar, e.g. ``("phase", "loss")``.
        leave: keep a finished bar on the screen.
        enabled: draw bars (default :func:`show_progress`).
    """

    def __init__(self, labels: Mapping[str, str] | None = None, postfix: Sequence[str] = (), *,
                 leave: bool = True, enabled: bool | None = None) -> None:
        self.enabled = show_progress() if enabled is None else enabled
        self.labels, self.postfix, self.leave = dict(labels or {}), tuple(postfix), leave
        self._bars: dict[str, tqdm[None]] = {}
        self._lock = threading.Lock()

    def __call__(self, event: ProgressEvent) -> None:
        if not self.enabled:
            return
        with self._lock:
            bar = self._bars.get(event.task)
            if bar is None:
                bar = tqdm(total=event.total, initial=event.done, desc=self.labels.get(event.task, event.task),
                           unit=event.unit, unit_scale=event.unit == "B", leave=self.leave, file=sys.stderr)
                self._bars[event.task] = bar
            if event.total != bar.total:
                bar.total = event.total
            shown = {key: _postfix_text(event.info[key]) for key in self.postfix if key in event.info}
            if shown:
                bar.set_postfix(shown, refresh=False)
            bar.update(event.done - bar.n)
            if event.finished:
                bar.close()
                del self._bars[event.task]

    def close(self) -> None:
        """Close every bar still open (a task that failed or stopped early)."""
        with self._lock:
            for bar in self._bars.values():
                bar.close()
            self._bars.clear()

    def __enter__(self) -> ProgressBars:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _postfix_text(value: object) -> str:
    return f"{value:.4f}" if isinstance(value, float) else str(value)


# --- storage options ------------------------------------------------------------------------


def parse_storage_options(items: Iterable[str], path: str | None = None) -> dict[str, Any]:
    """``--storage-options-file`` (a JSON object) updated by each ``--storage-option KEY=VALUE``
    (``true``/``false`` become booleans, anything else stays a string)."""
    import json

    out: dict[str, Any] = {}
    if path is not None:
        try:
            with open(path, encoding="utf-8") as fh:
                loaded = json.load(fh)
        except (OSError, ValueError) as exc:
            raise UserError(f"--storage-options-file {path}: not a readable JSON file ({exc})") from None
        if not isinstance(loaded, dict):
            raise UserError(f"--storage-options-file {path}: expected a JSON object of options")
        out.update(loaded)
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise UserError(f"--storage-option {item.split('=')[0]!r}...: not KEY=VALUE")
        out[key] = {"true": True, "false": False}.get(value.lower(), value)
    return out


def storage_option_flags(what: str) -> Callable[[F], F]:
    """Add ``-s/--storage-option KEY=VALUE`` (repeatable) and ``--storage-options-file JSON`` to a
    command; it receives them merged as ``storage_options`` (a dict, never echoed or logged)."""
    def decorate(func: F) -> F:
        @functools.wraps(func)
        def wrapper(*args: Any, storage_option: tuple[str, ...] = (), storage_options_file: str | None = None,
                    **kwargs: Any) -> Any:
            options = parse_storage_options(storage_option, storage_options_file)
            return func(*args, storage_options=options, **kwargs)

        wrapped = click.option(
            "--storage-options-file", type=click.Path(exists=True, dir_okay=False), default=None, metavar="JSON",
            help=f"fsspec options for {what} from a JSON object (keeps credentials off the command line).")(wrapper)
        wrapped = click.option(
            "-s", "--storage-option", "storage_option", multiple=True, metavar="KEY=VALUE",
            help=f"fsspec option for {what} (e.g. endpoint_url=http://..., key=..., secret=..., profile=NAME); "
                 "repeatable; never logged.")(wrapped)
        return wrapped  # type: ignore[return-value]
    return decorate
