"""Shared pydantic configuration and validators for every metadata model."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo

from uwlpd.errors import InvalidTrialIdError, MetadataError

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$"
"""Trial and calibration ids: safe as a path component on every backend."""

_ID_RE = re.compile(ID_PATTERN)


class StrictModel(BaseModel):
    """Base of all metadata models: unknown fields and loose types are rejected."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, validate_default=True)


def check_id(value: str, what: str = "trial id") -> str:
    """Return ``value`` if it is a valid id, else raise :class:`InvalidTrialIdError`."""
    if not isinstance(value, str) or not _ID_RE.fullmatch(value):
        raise InvalidTrialIdError(
            f"{what} {value!r} is invalid: ids are 1-128 characters of letters, digits, '_', '.', "
            "'-', starting with a letter or digit"
        )
    return value


def vocabulary_from(info: ValidationInfo) -> Mapping[str, Sequence[str | int]] | None:
    """The vocabulary extensions passed as validation context, if any."""
    context = info.context
    if isinstance(context, Mapping):
        vocab = context.get("vocabulary")
        if isinstance(vocab, Mapping):
            return vocab
    return None


def format_validation_error(exc: ValidationError, what: str, union_tags: tuple[str, ...] = ()) -> str:
    """Turn a pydantic error into one readable message that names every bad field.

    Args:
        exc: the pydantic error.
        what: what was validated, for the first line.
        union_tags: discriminator values pydantic puts first in a location; left out.
    """
    lines = [f"invalid {what}:"]
    for err in exc.errors():
        parts = list(err["loc"])
        if parts and parts[0] in union_tags:
            parts = parts[1:]
        loc = ".".join(str(p) for p in parts) or "(root)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field (not part of the schema)"
        lines.append(f"  {loc}: {msg}")
    return "\n".join(lines)


def validate_model(model: type[StrictModel], data: Any, what: str, context: Any = None) -> Any:
    """Validate ``data`` as ``model``, raising :class:`MetadataError` with a readable message."""
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        raise MetadataError(format_validation_error(exc, what)) from None


def drop_unknown(model: type[StrictModel], data: Any) -> Any:
    """``data`` without the top-level keys ``model`` does not know.

    Used for datasets of a newer minor format version, whose additions are optional by the
    versioning rules and are ignored by older readers.
    """
    if not isinstance(data, Mapping):
        return data
    return {k: v for k, v in data.items() if k in model.model_fields}
