"""Every exception and warning uwlpd raises.

One root, :class:`UwlpdError`. Each subclass also inherits the matching builtin, so callers
that already catch ``FileNotFoundError`` or ``ValueError`` keep working. Messages name the
file, trial or field that is wrong and, where there is one, what to do about it.
"""

from __future__ import annotations


class UwlpdError(Exception):
    """Root of every error uwlpd raises on purpose."""


class UwlpdWarning(UserWarning):
    """Root of every warning uwlpd emits."""


# --- metadata ---------------------------------------------------------------------------


class MetadataError(UwlpdError, ValueError):
    """Metadata (TrialMeta, DatasetInfo, ...) failed validation."""


class InvalidTrialIdError(MetadataError):
    """A trial or calibration id does not match ``^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$``."""


# --- format and store -------------------------------------------------------------------


class DatasetNotFoundError(UwlpdError, FileNotFoundError):
    """Nothing that looks like a uwlpd dataset exists at the given path or URL."""


class NotADatasetError(UwlpdError, ValueError):
    """A store exists but is not a uwlpd dataset (no ``uwlpd_format`` attribute)."""


class FormatVersionError(UwlpdError, ValueError):
    """The dataset's format version cannot be read by this uwlpd."""


class LayoutError(UwlpdError, ValueError):
    """A dataset's layout is wrong: missing array, wrong dtype or shape, bad attribute."""


class TrialNotFoundError(UwlpdError, KeyError):
    """No complete trial with that id in the dataset."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class CalibrationNotFoundError(UwlpdError, KeyError):
    """No calibration with that id in the dataset."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class TrialExistsError(UwlpdError, FileExistsError):
    """A trial with that id is already in the dataset and overwrite was not asked for."""


class DatasetExistsError(UwlpdError, FileExistsError):
    """A dataset already exists where a new one was to be created."""


class ReadOnlyError(UwlpdError, PermissionError):
    """A write was attempted on a dataset opened read-only."""


class WriteError(UwlpdError, OSError):
    """Writing a trial or dataset failed; the dataset is left as it was before."""


class UnsupportedBackendError(UwlpdError, ValueError):
    """No storage backend for the requested format or URL."""


# --- catalog and queries ----------------------------------------------------------------


class QueryError(UwlpdError, ValueError):
    """A query expression could not be parsed or evaluated."""


class QuerySyntaxError(QueryError):
    """A query expression is not valid syntax.

    Attributes:
        expression: the text that was parsed.
        position: 0-based character offset of the problem.
        expected: what the parser expected at that position.
    """

    def __init__(self, message: str, *, expression: str, position: int, expected: str) -> None:
        pointer = " " * position + "^"
        super().__init__(f"{message} at position {position}\n  {expression}\n  {pointer}")
        self.expression = expression
        self.position = position
        self.expected = expected


class UnknownFieldError(QueryError):
    """A query names a field that the catalog does not have."""


# --- optional dependencies --------------------------------------------------------------


class MissingDependencyError(UwlpdError, ImportError):
    """An optional dependency is not installed; the message gives the install command."""


def require(module: str, extra: str) -> object:
    """Import an optional dependency or raise :class:`MissingDependencyError`.

    Args:
        module: module name to import, e.g. ``"torch"``.
        extra: the uwlpd extra that installs it, e.g. ``"models"``.

    Returns:
        The imported module.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependencyError(
            f"{module!r} is needed for this; install it with: pip install 'uwlpd[{extra}]'"
        ) from exc
