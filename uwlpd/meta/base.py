"""Shared pydantic configuration and validators for every metadata model."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Self

from pydantic import BaseModel, ConfigDict, ValidationError, ValidationInfo

from uwlpd.errors import InvalidTrialIdError, MetadataError, ParamsError

ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$"
"""Trial and calibration ids: safe as a path component on every backend."""

_ID_RE = re.compile(ID_PATTERN)


class StrictModel(BaseModel):
    """Base of all metadata models: unknown fields and loose types are rejected."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, validate_default=True)


class ParamsModel(BaseModel):
    """Base of every ``*Params`` model: invalid values raise :class:`~uwlpd.errors.ParamsError`.

    The error names each bad field (``what`` says whose parameters they are), so callers (the
    CLI above all) need not catch pydantic's ``ValidationError``.
    """

    what: ClassVar[str] = "parameters"

    def __init__(self, /, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise _params_error(exc, self.what) from None

    @classmethod
    def model_validate(cls, obj: Any, *args: Any, **kwargs: Any) -> Self:
        """:meth:`pydantic.BaseModel.model_validate`, raising :class:`~uwlpd.errors.ParamsError`."""
        try:
            return super().model_validate(obj, *args, **kwargs)
        except ValidationError as exc:
            # pydantic validates through the overridden __init__, so its ParamsError may come wrapped
            errors = exc.errors()
            inner = errors[0].get("ctx", {}).get("error") if len(errors) == 1 and not errors[0]["loc"] else None
            raise (inner if isinstance(inner, ParamsError) else _params_error(exc, cls.what)) from None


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


def validation_problems(exc: ValidationError, union_tags: tuple[str, ...] = ()) -> list[tuple[str, str]]:
    """(dotted field, readable problem) for each error of a pydantic error.

    Args:
        exc: the pydantic error.
        union_tags: discriminator values pydantic puts first in a location; left out.
    """
    problems = []
    for err in exc.errors():
        parts = list(err["loc"])
        if parts and parts[0] in union_tags:
            parts = parts[1:]
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field (not part of the schema)"
        elif err["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")  # a validator's own sentence
        problems.append((".".join(str(p) for p in parts), msg))
    return problems


def format_problems(what: str, problems: Sequence[tuple[str, str]]) -> str:
    """``invalid WHAT:`` and one indented line per (field, problem)."""
    return "\n".join([f"invalid {what}:", *(f"  {loc}: {msg}" if loc else f"  {msg}" for loc, msg in problems)])


def format_validation_error(exc: ValidationError, what: str, union_tags: tuple[str, ...] = ()) -> str:
    """Turn a pydantic error into one readable message that names every bad field.

    Args:
        exc: the pydantic error.
        what: what was validated, for the first line.
        union_tags: discriminator values pydantic puts first in a location; left out.
    """
    return format_problems(what, validation_problems(exc, union_tags))


def _params_error(exc: ValidationError, what: str) -> ParamsError:
    problems = tuple(validation_problems(exc))
    return ParamsError(format_problems(what, problems), what, problems)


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
