"""Evaluating queries over frames: frame fields joined with the trial variables (docs/query.md).

An expression is parsed by :mod:`uwlpd.store.query_syntax` and checked by
:func:`~uwlpd.store.query.compile_query` as for trials. Each part of it that names trial fields
only is evaluated once per trial over the catalog and spread over the trial's frames; each
comparison of a frame field is evaluated over that field's numpy column, with the semantics of
:func:`uwlpd.store.query.compare` (exact integer comparisons, null only equal to null, no match
across families). Nothing is handed to ``eval`` or SQL.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final, TypeAlias

import numpy as np
import numpy.typing as npt

from uwlpd.store.query_syntax import And, Compare, CompareOp, Expr, In, Not, Or, Scalar, field_names

Mask: TypeAlias = npt.NDArray[np.bool_]



@dataclass(frozen=True)
class FrameColumn:
    """One frame field over all frames.

    Attributes:
        values: (N,) integers (int64, or int32 where every value fits) or (N,) bool.
        null: (N,) bool, True where the frame has no value; ``None`` when every frame has one.
    """

    values: np.ndarray
    null: Mask | None = None

    @property
    def is_bool(self) -> bool:
        return self.values.dtype == np.bool_


def _family(literal: Scalar) -> str:
    if literal is None:
        return "none"
    if isinstance(literal, bool):
        return "bool"
    return "num" if isinstance(literal, (int, float)) else "str"


def _present(column: FrameColumn, mask: Mask) -> Mask:
    return mask & ~column.null if column.null is not None else mask


def _int_operand(op: CompareOp, literal: int | float, dtype: np.dtype[Any]) -> tuple[CompareOp, int] | bool:
    """The comparison with an integer column of ``dtype`` as one with an integer literal that
    ``dtype`` holds, or the answer for every (non-null) value when the literal lies outside its
    range or between two integers."""
    if isinstance(literal, float) and not literal.is_integer():
        if op == "==":
            return False
        return ("<=", math.floor(literal)) if op in ("<", "<=") else (">=", math.ceil(literal))
    value, limits = int(literal), np.iinfo(dtype)
    if value > int(limits.max):
        return op in ("<", "<=")
    if value < int(limits.min):
        return op in (">", ">=")
    return op, value


_NUMPY_OPS: Final[dict[str, Callable[[np.ndarray, int], Mask]]] = {
    "==": np.equal, "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
}


def _compare_ints(values: np.ndarray, op: CompareOp, value: int) -> Mask:
    return _NUMPY_OPS[op](values, value)


def compare_column(column: FrameColumn, op: CompareOp, literal: Scalar) -> Mask:
    """``field OP literal`` over one frame column: (N,) bool."""
    n = len(column.values)
    if op == "!=":
        return ~compare_column(column, "==", literal)
    family = _family(literal)
    if family == "none":
        if op == "==" and column.null is not None:
            return column.null.copy()
        return np.zeros(n, dtype=bool)
    if family != ("bool" if column.is_bool else "num"):
        return np.zeros(n, dtype=bool)
    if column.is_bool:
        return _present(column, _compare_ints(column.values, op, bool(literal)))
    assert isinstance(literal, (int, float))
    operand = _int_operand(op, literal, column.values.dtype)
    if isinstance(operand, bool):
        return _present(column, np.full(n, operand, dtype=bool))
    return _present(column, _compare_ints(column.values, *operand))


def member_column(column: FrameColumn, values: tuple[Scalar, ...]) -> Mask:
    """``field in [values]`` over one frame column: (N,) bool."""
    mask = np.zeros(len(column.values), dtype=bool)
    for value in dict.fromkeys((type(v), v) for v in values):
        mask |= compare_column(column, "==", value[1])
    return mask


class FrameEvaluator:
    """Evaluates a checked expression over frames.

    Args:
        columns: frame field -> its column.
        n_frames: frames in all.
        trial_mask: (expression over trial fields only) -> (n_trials,) bool.
        expand: (n_trials,) bool -> (n_frames,) bool, each trial's value on each of its frames.
    """

    def __init__(self, columns: Mapping[str, FrameColumn], n_frames: int,
                 trial_mask: Callable[[Expr], Mask], expand: Callable[[Mask], Mask]) -> None:
        self.columns = columns
        self.n_frames = n_frames
        self._trial_mask = trial_mask
        self._expand = expand

    def _trial_only(self, expr: Expr) -> bool:
        return not any(name in self.columns for name in field_names(expr))

    def evaluate(self, expr: Expr) -> Mask:
        """(n_frames,) bool: the frames that satisfy ``expr``."""
        if self._trial_only(expr):
            return self._expand(self._trial_mask(expr))
        match expr:
            case Compare(name, op, literal):
                return compare_column(self.columns[name], op, literal)
            case In(name, values, negated):
                mask = member_column(self.columns[name], values)
                return ~mask if negated else mask
            case Not(operand):
                return ~self.evaluate(operand)
            case And(operands) | Or(operands):
                return self._combine(expr, operands)
        raise TypeError(f"not a query expression: {expr!r}")

    def _combine(self, expr: And | Or, operands: tuple[Expr, ...]) -> Mask:
        """And/Or: the operands over trial fields only are evaluated together, once per trial."""
        trial = tuple(op for op in operands if self._trial_only(op))
        frame = [op for op in operands if not self._trial_only(op)]
        parts = [self.evaluate(op) for op in frame]
        if trial:
            grouped: Expr = trial[0] if len(trial) == 1 else type(expr)(trial)
            parts.insert(0, self._expand(self._trial_mask(grouped)))
        mask = parts[0]  # every part is a new array, so combining in place is safe
        for part in parts[1:]:
            if isinstance(expr, And):
                mask &= part
            else:
                mask |= part
        return mask
