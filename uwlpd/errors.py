"""Every exception and warning uwlpd raises.

One root, :class:`UwlpdError`. Each subclass also inherits the matching builtin, so callers
that already catch ``FileNotFoundError`` or ``ValueError`` keep working. Messages name the
file, trial or field that is wrong and, where there is one, what to do about it.
"""

from __future__ import annotations

from typing import Any


class UwlpdError(Exception):
    """Root of every error uwlpd raises on purpose."""


class UwlpdWarning(UserWarning):
    """Root of every warning uwlpd emits."""


# --- metadata ---------------------------------------------------------------------------


class ParamsError(UwlpdError, ValueError):
    """Parameters of a step (``*Params``: training, ground truth, synth, calibration, ...) are invalid.

    The message names every bad field and what is wrong with it.

    Attributes:
        what: whose parameters (``"training parameters"``).
        problems: (field, what is wrong) per problem; the field is dotted for nested values and
            empty for a problem of the whole (a check across fields).
    """

    def __init__(self, message: str, what: str = "parameters", problems: tuple[tuple[str, str], ...] = ()) -> None:
        super().__init__(message)
        self.what, self.problems = what, problems


class MetadataError(UwlpdError, ValueError):
    """Metadata (TrialMeta, DatasetInfo, ...) failed validation."""


class InvalidTrialIdError(MetadataError):
    """A trial or calibration id does not match ``^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$``."""


class RadiometryError(MetadataError):
    """A thermal radiometry profile is malformed: an unknown preset, a scale that is not a
    positive number, a relative profile with a scale."""


class NoTemperatureError(UwlpdError, ValueError):
    """A temperature was asked of thermal counts whose radiometry is ``relative`` (no scale)."""


# --- format and store -------------------------------------------------------------------


class DatasetNotFoundError(UwlpdError, FileNotFoundError):
    """Nothing that looks like a uwlpd dataset exists at the given path or URL."""


class NotADatasetError(UwlpdError, ValueError):
    """A store exists but is not a uwlpd dataset (no ``uwlpd_format`` attribute)."""


class FormatVersionError(UwlpdError, ValueError):
    """The dataset's format version cannot be read by this uwlpd."""


class LayoutError(UwlpdError, ValueError):
    """A dataset's layout is wrong: missing array, wrong dtype or shape, bad attribute."""


class CorruptDataError(LayoutError):
    """Stored bytes are damaged: a checksum that does not match, a truncated file, a chunk that
    does not decode. The message names the file; re-write the trial or restore the file."""


class ColorCodecError(UwlpdError, ValueError):
    """A color codec spec is malformed (``--color-codec``), or the dataset cannot hold it: a
    lossy codec for HDF5, a codec other than the one the dataset was created with."""


class ReadThreadsError(UwlpdError, ValueError):
    """The number of threads asked for reading (``UWLPD_READ_THREADS``, ``set_read_threads``)
    is not a positive integer."""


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


class StorageAccessError(UwlpdError, PermissionError):
    """A dataset's storage (an object store, a remote file system) refused access or could not be
    reached: no or wrong credentials, a denied request, an unreachable endpoint. The message names
    the URL; the original exception is the ``__cause__``."""


class UnsupportedBackendError(UwlpdError, ValueError):
    """No storage backend for the requested format or URL."""


class DatasetLockedError(UwlpdError, BlockingIOError):
    """Another process is writing the dataset (it holds the dataset's lock).

    Attributes:
        holder: what the lock file says about its holder (``pid``, ``host``, ``since``), where it
            could be read.
    """

    def __init__(self, message: str, holder: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.holder = holder or {}

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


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
        shown, offset = _excerpt(expression, position)
        super().__init__(f"{message} at position {position}\n  {shown}\n  {' ' * offset}^")
        self.expression = expression
        self.position = position
        self.expected = expected


def _excerpt(text: str, position: int, context: int = 60) -> tuple[str, int]:
    """``text`` as it can be shown on one terminal line, and where ``position`` falls in it.

    At most ``context`` characters either side of ``position`` (``...`` marks a cut);
    characters that are not printable (control characters, newlines, escape sequences) are
    shown as their Python escapes, so a message never carries them to the terminal.
    """
    start, end = max(position - context, 0), min(position + context, len(text))

    def show(part: str) -> str:
        return "".join(c if c.isprintable() else repr(c)[1:-1] for c in part)

    before = ("..." if start > 0 else "") + show(text[start:position])
    after = show(text[position:end]) + ("..." if end < len(text) else "")
    return before + after, len(before)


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


# --- exports ------------------------------------------------------------------------------


class ExportError(UwlpdError, ValueError):
    """An export (e.g. ``uwlpd export rerun``) was asked for something it cannot write."""


# --- synthetic data ---------------------------------------------------------------------


class SynthError(UwlpdError, ValueError):
    """Synthetic data could not be generated or read: bad parameters or a damaged truth file."""


class SynthTruthNotFoundError(SynthError, FileNotFoundError):
    """A recording has no generator truth (``truth.npz``) beside it."""


class SynthOutputExistsError(SynthError, FileExistsError):
    """The output of a synth command already exists and overwriting was not asked for."""


# --- recordings -------------------------------------------------------------------------


class RecordingError(UwlpdError, ValueError):
    """A raw recording cannot be read as a trial; the message names the file and stream."""


class RecordingNotFoundError(RecordingError, FileNotFoundError):
    """No recording at the given path."""


class NoImageStreamsError(RecordingError):
    """A recording holds no image streams (no sensor_msgs Image or CompressedImage)."""


class UnsupportedEncodingError(RecordingError):
    """An image encoding uwlpd does not read."""


class CorruptRecordingError(RecordingError):
    """A recording is truncated or corrupt."""


class StreamShapeError(RecordingError):
    """Frame sizes change within a stream."""


class ImageTooLargeError(UnsupportedEncodingError):
    """A compressed image declares more pixels in its header than the decoded-size limit
    (``max_image_pixels``); it is refused before it is decoded. The message names the file,
    topic, size and the option that raises the limit."""


class MissingStreamError(RecordingError, LookupError):
    """A recording lacks a stream that is asked for (``Recording.depth``, ``Recording.require``).

    The message names the recording, the missing role, the streams present and each image topic
    that was not used, with why. ``roles`` holds the missing roles.
    """

    def __init__(self, message: str, roles: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.roles = roles


# --- releases ---------------------------------------------------------------------------


class ReleaseError(UwlpdError):
    """A dataset release could not be built, read, verified, compared or published."""


class ReleaseNotFoundError(ReleaseError, FileNotFoundError):
    """Nothing at the given path or URL, or a file a release needs is missing."""


class ReleaseExistsError(ReleaseError, FileExistsError):
    """A release already exists where a new one was to be built or published."""


class ManifestError(ReleaseError, ValueError):
    """A release's ``manifest.json`` is unreadable or does not validate."""


class IncompleteReleaseError(ReleaseError, ValueError):
    """A release has no ``manifest.json``: it was never finished (or is half published)."""


class VersionBumpError(ReleaseError, ValueError):
    """A release's version does not fit its changes under the semver rules."""


class SplitError(ReleaseError, ValueError):
    """A split is malformed, names an unknown field, or is not in the release."""


class ReleaseVerifyError(ReleaseError, ValueError):
    """A release's files do not match its manifest (missing, extra or changed files)."""


class PublishError(ReleaseError, OSError):
    """Uploading a release failed; the target has no manifest, so the release is invisible."""


class ReleaseStorageError(ReleaseError, OSError):
    """The storage holding a release (a directory or an object store) could not be reached or read."""


class ReleasePathError(ReleaseError, ValueError):
    """A path in a release, in its manifest or in a dataset to release is unsafe: a symbolic
    link, not a regular file, absolute, or leaving the release (``..``). The message names it."""


class ReleaseBusyError(ReleaseError, BlockingIOError):
    """Another process is building or publishing the same release; the message names its pid."""


class SignatureError(ReleaseError, ValueError):
    """A signing key, public key or release signature cannot be read, or does not match."""


# --- models and evaluation --------------------------------------------------------------


class ShapeError(UwlpdError, ValueError):
    """An array or tensor has the wrong shape, dtype or value range; the message gives both."""


class UnknownModelError(UwlpdError, KeyError):
    """No model, input type or fusion mode by that name; the message lists the known ones."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class LoaderError(UwlpdError, ValueError):
    """A loader cannot serve what was asked: no frames selected, a target the trials lack, ..."""


class EvaluationError(UwlpdError, ValueError):
    """An evaluation cannot be computed: bad thresholds, slack or run directory."""


# --- pictures ---------------------------------------------------------------------------


class FrameIndexError(UwlpdError, IndexError):
    """A frame index outside a trial's ``-T..T-1``; the message names the trial and its length."""


class ImageWriteError(UwlpdError, OSError):
    """A picture could not be written; the message names the file."""


class SiteError(UwlpdError, ValueError):
    """A dataset browser cannot be built (``uwlpd browse``): a query that matches no trial, bad
    build parameters; the message names the dataset or the setting."""


class SiteExistsError(SiteError, FileExistsError):
    """The output of ``uwlpd browse`` exists and is not a site it built: it is never replaced."""


# --- calibration and ground truth -------------------------------------------------------


class CalibrationError(UwlpdError, ValueError):
    """A calibration cannot be computed or is too poor to use.

    Attributes:
        report: what was found in the views before it failed (a ``CalibrationReport``), when
            there were views, so that they can still be drawn; else ``None``.
    """

    report: Any = None


class UnlockedDatasetWarning(UwlpdWarning):
    """A writer goes on without the dataset's lock: its store offers no conditional create."""


class CalibrationWarning(UwlpdWarning):
    """A calibration was computed but something about it is weak (a lens from few or alike views)."""


class GroundTruthError(UwlpdError, ValueError):
    """A ground-truth step cannot run on a trial (e.g. no table plane found)."""


class ThermalBitDepthError(GroundTruthError):
    """Ground truth was asked of 8-bit thermal frames with a temperature scale; 8-bit thermal
    images (display output) carry no temperature, only the ``relative`` profile fits them."""


# --- ingest -----------------------------------------------------------------------------


class IngestError(UwlpdError, RuntimeError):
    """One or more sources (recordings, render folders) failed to ingest; the message lists them."""


# --- training ---------------------------------------------------------------------------


class TrainingError(UwlpdError, ValueError):
    """A training run cannot start or go on: bad parameters, or nothing to train on."""


class TrainingInterrupted(UwlpdError, RuntimeError):
    """SIGINT or SIGTERM stopped a training run; a checkpoint of the last finished step was written.

    Attributes:
        step: steps done (the checkpoint's step).
        checkpoint: path of that checkpoint.
        signal_name: ``SIGINT`` or ``SIGTERM``.
    """

    def __init__(self, message: str, *, step: int, checkpoint: str, signal_name: str) -> None:
        super().__init__(message)
        self.step, self.checkpoint, self.signal_name = step, checkpoint, signal_name


class RunDirError(TrainingError):
    """A run directory is missing, incomplete, already used, or does not match the run asked for."""


class CheckpointError(TrainingError):
    """A checkpoint cannot be read, or does not fit the run's model."""


class SimIngestError(IngestError, ValueError):
    """A simulated render folder cannot be ingested: bad name, missing frames, bad ground truth."""
