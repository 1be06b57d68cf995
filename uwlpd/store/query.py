"""The query expression language of the trial catalog (docs/query.md).

An expression such as ``source == "mug" and fill >= 60 and motion != "high"`` is split into
tokens by a hand-written tokenizer, parsed by recursive descent into an immutable AST, checked
against the catalog's field names, and evaluated column-wise with numpy. Nothing in an
expression is ever handed to ``eval``, ``exec`` or SQL.

Grammar (``not`` binds tighter than ``and``, which binds tighter than ``or``)::

    expression := disjunction END
    disjunction := conjunction ("or" conjunction)*
    conjunction := negation ("and" negation)*
    negation    := "not" negation | "(" disjunction ")" | comparison
    comparison  := FIELD OP literal | FIELD ["not"] "in" "[" [literal ("," literal)*] "]"
    OP          := "==" | "!=" | "<" | "<=" | ">" | ">="
    literal     := STRING | NUMBER | "true" | "false" | "True" | "False" | "null" | "None"
"""

from __future__ import annotations

import difflib
import functools
import math
import operator
import re
import unicodedata
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final, Literal, NamedTuple, TypeAlias, cast

import numpy as np
import numpy.typing as npt

from uwlpd.errors import QueryError, QuerySyntaxError, UnknownFieldError

Scalar: TypeAlias = str | int | float | bool | None
CompareOp: TypeAlias = Literal["==", "!=", "<", "<=", ">", ">="]
Mask: TypeAlias = npt.NDArray[np.bool_]

MAX_LENGTH: Final = 10_000
"""Longest expression accepted, characters."""

MAX_DEPTH: Final = 100
"""Deepest nesting of parentheses and ``not`` accepted."""

KEYWORDS: Final = frozenset({"and", "or", "not", "in", "true", "false", "True", "False", "null", "None"})
"""Words that are part of the language and so can never be field names."""

_CONSTANTS: Final[dict[str, Scalar]] = {
    "true": True, "True": True, "false": False, "False": False, "null": None, "None": None,
}
_OPAQUE: Final = object()
_SCALAR_TYPES: Final = (str, int, float, np.generic, type(None))
_ESCAPABLE: Final = frozenset("\\\"'")
_HINTS: Final = {"=": "; use '==' to compare", "&": "; use 'and'", "|": "; use 'or'", "!": "; use 'not'"}

_EXPECT_LITERAL: Final = "a literal (string, number, true, false or null)"


# --- AST --------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Compare:
    """``field OP value``, e.g. ``fill >= 60``."""

    field: str
    op: CompareOp
    value: Scalar


@dataclass(frozen=True, slots=True)
class In:
    """``field in [values]`` or, with ``negated``, ``field not in [values]``."""

    field: str
    values: tuple[Scalar, ...]
    negated: bool = False


@dataclass(frozen=True, slots=True)
class Not:
    """``not operand``."""

    operand: Expr


@dataclass(frozen=True, slots=True)
class And:
    """``a and b and ...`` (two or more operands)."""

    operands: tuple[Expr, ...]


@dataclass(frozen=True, slots=True)
class Or:
    """``a or b or ...`` (two or more operands)."""

    operands: tuple[Expr, ...]


Expr: TypeAlias = Compare | In | Not | And | Or


# --- tokenizer --------------------------------------------------------------------------


_Kind: TypeAlias = Literal["name", "keyword", "op", "punct", "string", "number", "end"]


class _Token(NamedTuple):
    kind: _Kind
    text: str
    value: Scalar
    pos: int


_SPACE = re.compile(r"[ \t\r\n]*")
_TOKEN = re.compile(
    r"(?P<number>-?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*)"
    r"|(?P<op>==|!=|<=|>=|<|>)|(?P<punct>[()\[\],])",
    re.ASCII,
)
_STRING = {q: re.compile(rf"{q}((?:[^{q}\\]|\\.)*){q}", re.DOTALL) for q in "\"'"}
_ESCAPE = re.compile(r"\\(.)", re.DOTALL)


def _syntax_error(text: str, pos: int, message: str, expected: str) -> QuerySyntaxError:
    return QuerySyntaxError(message, expression=text, position=pos, expected=expected)


def _skip_space(text: str, pos: int) -> int:
    match = _SPACE.match(text, pos)
    return match.end() if match is not None else pos


def _tokens(text: str) -> Iterator[_Token]:
    """Yield the tokens of ``text`` lazily, so the leftmost problem is the one reported."""
    pos = _skip_space(text, 0)
    while pos < len(text):
        token = _read_string(text, pos) if text[pos] in _STRING else _read_token(text, pos)
        yield token
        pos = _skip_space(text, token.pos + len(token.text))
    yield _Token("end", "", None, len(text))


def _read_token(text: str, pos: int) -> _Token:
    match = _TOKEN.match(text, pos)
    if match is None:
        raise _bad_character(text, pos)
    kind, word = cast(_Kind, match.lastgroup), match.group()
    if kind == "number":
        return _Token(kind, word, _number_value(text, pos, word), pos)
    if kind == "name" and word in KEYWORDS:
        return _Token("keyword", word, _CONSTANTS.get(word), pos)
    return _Token(kind, word, word, pos)


def _bad_character(text: str, pos: int) -> QuerySyntaxError:
    char = text[pos]
    if ord(char) > 127:
        name = unicodedata.name(char, "unnamed")
        return _syntax_error(
            text, pos, f"non-ASCII character U+{ord(char):04X} ({name}) outside a string literal",
            "ASCII text (other characters are allowed only inside quotes)",
        )
    return _syntax_error(
        text, pos, f"unexpected character {char!r}{_HINTS.get(char, '')}",
        "a field name, literal, operator, parenthesis, bracket or comma",
    )


def _read_string(text: str, pos: int) -> _Token:
    quote = text[pos]
    match = _STRING[quote].match(text, pos)
    if match is None:
        raise _syntax_error(text, pos, "unterminated string", f"a closing {quote}")
    body = match.group(1)
    for escape in _ESCAPE.finditer(body):
        if escape.group(1) not in _ESCAPABLE:
            raise _syntax_error(
                text, pos + 1 + escape.start(), f"invalid escape sequence {escape.group()!r} in string",
                "one of \\\\, \\\" or \\' after a backslash",
            )
    return _Token("string", match.group(), _ESCAPE.sub(r"\1", body), pos)


def _number_value(text: str, pos: int, literal: str) -> int | float:
    try:
        value: int | float = float(literal) if any(c in literal for c in ".eE") else int(literal)
    except ValueError:
        raise _syntax_error(text, pos, "number literal is too long", "a shorter number") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise _syntax_error(text, pos, "number literal is out of range", "a finite number")
    return value


# --- parser -----------------------------------------------------------------------------


class _Parser:
    """Recursive-descent parser over the lazy token stream of one expression."""

    def __init__(self, text: str) -> None:
        self.text = text
        self._stream = _tokens(text)
        self.token = next(self._stream)
        self._depth = 0

    def parse(self) -> Expr:
        if self._is("end"):
            raise _syntax_error(self.text, self.token.pos, "empty expression", "an expression")
        expr = self._disjunction()
        if not self._is("end"):
            raise self._error("'and', 'or' or the end of the expression", "trailing input: ")
        return expr

    def _advance(self) -> _Token:
        token = self.token
        self.token = next(self._stream)
        return token

    def _is(self, kind: str) -> bool:
        return self.token.kind == kind

    def _at(self, text: str) -> bool:
        return self.token.kind in ("keyword", "op", "punct") and self.token.text == text

    def _error(self, expected: str, prefix: str = "", context: str = "", hint: str = "") -> QuerySyntaxError:
        found = "the end of the expression" if self.token.kind == "end" else repr(self.token.text)
        message = f"{prefix}expected {expected}{context}, found {found}{hint}"
        return _syntax_error(self.text, self.token.pos, message, expected)

    def _accept(self, text: str) -> bool:
        if self._at(text):
            self._advance()
            return True
        return False

    def _expect(self, text: str) -> None:
        if not self._accept(text):
            raise self._error(repr(text))

    def _disjunction(self) -> Expr:
        operands = [self._conjunction()]
        while self._accept("or"):
            operands.append(self._conjunction())
        return operands[0] if len(operands) == 1 else Or(tuple(operands))

    def _conjunction(self) -> Expr:
        operands = [self._negation()]
        while self._accept("and"):
            operands.append(self._negation())
        return operands[0] if len(operands) == 1 else And(tuple(operands))

    def _negation(self) -> Expr:
        if not (self._at("not") or self._at("(")):
            return self._comparison()
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _syntax_error(
                self.text, self.token.pos, f"expression nests more than {MAX_DEPTH} levels deep",
                f"at most {MAX_DEPTH} nested parentheses and 'not's",
            )
        if self._advance().text == "not":
            expr: Expr = Not(self._negation())
        else:
            expr = self._disjunction()
            self._expect(")")
        self._depth -= 1
        return expr

    def _comparison(self) -> Expr:
        if not self._is("name"):
            keyword = self._is("keyword") and self.token.text not in _CONSTANTS
            raise self._error("a field name", hint=" (a keyword)" if keyword else "")
        name = self._advance().text
        if self._is("op"):
            op = cast(CompareOp, self._advance().text)
            return Compare(name, op, self._literal())
        negated = self._accept("not")
        if negated and not self._accept("in"):
            raise self._error("'in' after 'not'")
        if not negated and not self._accept("in"):
            bare = self._is("end") or self._at("and") or self._at("or") or self._at(")")
            raise self._error("a comparison operator, 'in' or 'not in'", context=f" after field {name!r}",
                              hint=f"; a bool field is tested with {name} == true" if bare else "")
        return In(name, self._list(), negated)

    def _list(self) -> tuple[Scalar, ...]:
        self._expect("[")
        values: list[Scalar] = []
        if not self._at("]"):
            values.append(self._literal())
            while self._accept(","):
                values.append(self._literal())
        if not self._accept("]"):
            raise self._error("',' or ']'")
        return tuple(values)

    def _literal(self) -> Scalar:
        token = self.token
        if token.kind in ("string", "number") or (token.kind == "keyword" and token.text in _CONSTANTS):
            return self._advance().value
        if token.kind == "name":
            raise self._error(_EXPECT_LITERAL, hint=f"; strings need quotes: \"{token.text}\"")
        raise self._error(_EXPECT_LITERAL)


@functools.lru_cache(maxsize=512)
def parse(expression: str) -> Expr:
    """Parse a query expression into its AST.

    Args:
        expression: the text, e.g. ``'source == "mug" and fill >= 60'``.

    Returns:
        The root node. Nodes are frozen and may be shared: results are cached.

    Raises:
        QuerySyntaxError: with the 0-based ``position`` of the first problem and what was
            ``expected`` there; also for empty, too long (> MAX_LENGTH) or too deeply nested
            (> MAX_DEPTH) expressions and for non-ASCII characters outside string literals.
    """
    if len(expression) > MAX_LENGTH:
        raise _syntax_error(
            expression, MAX_LENGTH, f"expression is {len(expression)} characters long, over the "
            f"limit of {MAX_LENGTH}", f"at most {MAX_LENGTH} characters",
        )
    return _Parser(expression).parse()


def field_names(expr: Expr) -> tuple[str, ...]:
    """The field names an expression uses, in order of first appearance."""
    match expr:
        case Compare(name) | In(name):
            return (name,)
        case Not(operand):
            return field_names(operand)
        case And(operands) | Or(operands):
            return tuple(dict.fromkeys(n for op in operands for n in field_names(op)))
    raise TypeError(f"not a query expression: {expr!r}")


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
