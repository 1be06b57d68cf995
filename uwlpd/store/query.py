"""Checking and evaluating catalog queries (docs/query.md).

:mod:`uwlpd.store.query_syntax` parses an expression into an AST; here it is checked against
the catalog's field names and evaluated column-wise with numpy (:func:`compile_query`), or on
one row in plain Python (:func:`matches`, the reference the tests compare with).
"""

from __future__ import annotations

import difflib
import operator
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, TypeAlias

import numpy as np
import numpy.typing as npt

from uwlpd.errors import QueryError, UnknownFieldError
from uwlpd.store.query_syntax import (
    KEYWORDS,
    MAX_DEPTH,
    MAX_LENGTH,
    And,
    Compare,
    CompareOp,
    Expr,
    In,
    Not,
    Or,
    Scalar,
    field_names,
    parse,
)

Mask: TypeAlias = npt.NDArray[np.bool_]

_OPAQUE: Final = object()
_SCALAR_TYPES: Final = (str, int, float, np.generic, type(None))

# --- semantics --------------------------------------------------------------------------


def _kind(value: object) -> str:
    """The comparison domain of a value: 'none', 'bool', 'num', 'str' or 'other'."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, (int, float)):
        return "num" if value == value else "other"
    return "str" if isinstance(value, str) else "other"


_ORDER: Final[dict[str, Callable[[Any, Any], bool]]] = {
    "<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
}


def compare(value: object, op: CompareOp, literal: Scalar) -> bool:
    """Apply one comparison to one value with the language's semantics (docs/query.md).

    Equality holds only within one domain (bool, number, string, null), so ``true`` never
    equals ``1``; ``!=`` is its negation. Ordering holds only between two numbers, two strings
    or two bools, and is False for null, NaN and mixed domains.
    """
    value = value.item() if isinstance(value, np.generic) else value
    kind = _kind(value)
    if op == "==" or op == "!=":
        equal = kind == _kind(literal) and kind != "other" and value == literal
        return equal if op == "==" else not equal
    if kind != _kind(literal) or kind in ("none", "other"):
        return False
    return bool(_ORDER[op](value, literal))


def matches(expr: Expr, row: Mapping[str, object]) -> bool:
    """Evaluate an expression on one row (a field it lacks is null), in plain Python."""
    match expr:
        case Compare(name, op, literal):
            return compare(row.get(name), op, literal)
        case In(name, values, negated):
            return any(compare(row.get(name), "==", v) for v in values) != negated
        case Not(operand):
            return not matches(operand, row)
        case And(operands):
            return all(matches(op, row) for op in operands)
        case Or(operands):
            return any(matches(op, row) for op in operands)
    raise TypeError(f"not a query expression: {expr!r}")


# --- columnar evaluation ----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Domain:
    """The values of one domain in a column: sorted distinct values and each row's rank."""

    uniques: list[Any]
    ranks: dict[Any, int]
    codes: npt.NDArray[np.int32]  # rank of the row's value, -1 where the row is not in the domain


@dataclass(frozen=True, slots=True)
class _Column:
    """A column prepared for vectorised comparisons; built once and kept in the cache."""

    source: Sequence[object]
    n_rows: int
    none: Mask
    domains: dict[str, _Domain]


def _prepare(values: Sequence[object]) -> _Column:
    try:
        uniques, inverse = _factorize(values)
    except TypeError:  # an unhashable value: it equals nothing, like any other foreign value
        uniques, inverse = _factorize([v if isinstance(v, _SCALAR_TYPES) else _OPAQUE for v in values])
    kinds = [_kind(u) for u in uniques]
    none = np.array([k == "none" for k in kinds], dtype=bool)[inverse]
    domains = {}
    for kind in ("bool", "num", "str"):
        members = {u for u, k in zip(uniques, kinds, strict=True) if k == kind}
        if members:
            ordered = sorted(members)
            ranks = {u: r for r, u in enumerate(ordered)}
            table = [ranks[u] if k == kind else -1 for u, k in zip(uniques, kinds, strict=True)]
            domains[kind] = _Domain(ordered, ranks, np.array(table, dtype=np.int32)[inverse])
    return _Column(values, len(values), none, domains)


def _factorize(values: Sequence[object]) -> tuple[list[Any], npt.NDArray[np.intp]]:
    """Distinct values (1, 1.0 and True kept apart) and each row's index into them."""
    index: dict[tuple[type, object], int] = {}
    codes = (index.setdefault((v.__class__, v), len(index)) for v in values)
    inverse = np.fromiter(codes, dtype=np.intp, count=len(values))
    return [v.item() if isinstance(v, np.generic) else v for _, v in index], inverse


def _compare_mask(column: _Column, op: CompareOp, literal: Scalar) -> Mask:
    if op == "!=":
        return ~_compare_mask(column, "==", literal)
    if literal is None:
        return column.none.copy() if op == "==" else np.zeros(column.n_rows, dtype=bool)
    domain = column.domains.get(_kind(literal))
    if domain is None:
        return np.zeros(column.n_rows, dtype=bool)
    codes = domain.codes
    if op == "==":
        rank = domain.ranks.get(literal)
        return codes == rank if rank is not None else np.zeros(column.n_rows, dtype=bool)
    below, upto = bisect_left(domain.uniques, literal), bisect_right(domain.uniques, literal)
    if op == "<":
        return (codes >= 0) & (codes < below)
    if op == "<=":
        return (codes >= 0) & (codes < upto)
    return codes >= (upto if op == ">" else below)


def _member_mask(column: _Column, values: tuple[Scalar, ...]) -> Mask:
    mask = column.none.copy() if None in values else np.zeros(column.n_rows, dtype=bool)
    for kind, domain in column.domains.items():
        hits = [domain.ranks[v] for v in values if _kind(v) == kind and v in domain.ranks]
        if hits:
            table = np.zeros(len(domain.uniques) + 1, dtype=bool)  # the last entry serves code -1
            table[hits] = True
            mask |= table[domain.codes]
    return mask


def _evaluate(expr: Expr, columns: Mapping[str, _Column]) -> Mask:
    match expr:
        case Compare(name, op, literal):
            return _compare_mask(columns[name], op, literal)
        case In(name, values, negated):
            mask = _member_mask(columns[name], values)
            return ~mask if negated else mask
        case Not(operand):
            return ~_evaluate(operand, columns)
        case And(operands):
            mask = _evaluate(operands[0], columns)
            for operand in operands[1:]:
                mask &= _evaluate(operand, columns)
            return mask
        case Or(operands):
            mask = _evaluate(operands[0], columns)
            for operand in operands[1:]:
                mask |= _evaluate(operand, columns)
            return mask
    raise TypeError(f"not a query expression: {expr!r}")


def _unknown_field(name: str, fields: Sequence[str]) -> UnknownFieldError:
    valid = sorted(set(fields))
    close = difflib.get_close_matches(name, valid, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    return UnknownFieldError(f"unknown field {name!r} in query{hint} Valid fields: {', '.join(valid)}")


@dataclass(frozen=True, slots=True)
class CompiledQuery:
    """A parsed expression whose field names have been checked against a catalog.

    Attributes:
        expression: the source text.
        expr: the AST.
        fields: the field names the expression uses.
    """

    expression: str
    expr: Expr
    fields: frozenset[str]

    def evaluate(self, columns: Mapping[str, Sequence[Scalar]], n_rows: int, cache: dict[str, Any]) -> Mask:
        """Evaluate the query over a column-oriented table.

        Args:
            columns: field name -> one value per row (``None`` where a row lacks the field).
            n_rows: number of rows; every used column must have this length.
            cache: scratch space owned by the table and reused across queries; prepared
                columns are kept under ``"query.column:<name>"``. Columns must not be mutated
                in place while their cache entry lives.

        Returns:
            Boolean mask, shape (n_rows,), True where a row satisfies the query.

        Raises:
            UnknownFieldError: a used field is not in ``columns``.
            QueryError: a used column does not have ``n_rows`` values.
        """
        prepared = {name: self._column(name, columns, n_rows, cache) for name in self.fields}
        return np.asarray(_evaluate(self.expr, prepared), dtype=bool).reshape(n_rows)

    @staticmethod
    def _column(
        name: str, columns: Mapping[str, Sequence[Scalar]], n_rows: int, cache: dict[str, Any]
    ) -> _Column:
        if name not in columns:
            raise _unknown_field(name, list(columns))
        values = columns[name]
        if len(values) != n_rows:
            raise QueryError(f"column {name!r} has {len(values)} values but the table has {n_rows} rows")
        key = f"query.column:{name}"
        entry = cache.get(key)
        if not (isinstance(entry, _Column) and entry.source is values and entry.n_rows == n_rows):
            entry = cache[key] = _prepare(values)
        return entry


def compile_query(expression: str, fields: Sequence[str]) -> CompiledQuery:
    """Parse ``expression`` and check every field it names against ``fields``.

    Args:
        expression: query text (see the module docstring for the grammar).
        fields: the field names of the table to be queried.

    Returns:
        The compiled query.

    Raises:
        QuerySyntaxError: the text is not a valid expression.
        UnknownFieldError: a field is not in ``fields``; the message lists the valid names and
            suggests the closest one.
    """
    expr = parse(expression)
    used = field_names(expr)
    known = set(fields)
    for name in used:
        if name not in known:
            raise _unknown_field(name, fields)
    return CompiledQuery(expression, expr, frozenset(used))


__all__ = [
    "KEYWORDS", "MAX_DEPTH", "MAX_LENGTH", "And", "Compare", "CompareOp", "CompiledQuery", "Expr",
    "In", "Not", "Or", "Scalar", "compare", "compile_query", "field_names", "matches", "parse",
]
