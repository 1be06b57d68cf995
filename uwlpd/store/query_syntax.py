"""The query expression language of the trial catalog (docs/query.md): tokens, AST, parser.

An expression such as ``source == "mug" and fill >= 60 and motion != "high"`` is split into
tokens by a hand-written tokenizer and parsed by recursive descent into an immutable AST.
Nothing in an expression is ever handed to ``eval``, ``exec`` or SQL; :mod:`uwlpd.store.query`
checks the AST against the catalog's fields and evaluates it.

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

import functools
import math
import re
import unicodedata
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Final, Literal, NamedTuple, TypeAlias, cast

from uwlpd.errors import QuerySyntaxError

Scalar: TypeAlias = str | int | float | bool | None
CompareOp: TypeAlias = Literal["==", "!=", "<", "<=", ">", ">="]

MAX_LENGTH: Final = 10_000
"""Longest expression accepted, characters."""

MAX_DEPTH: Final = 100
"""Deepest nesting of parentheses and ``not``'s accepted."""

KEYWORDS: Final = frozenset({"and", "or", "not", "in", "true", "false", "True", "False", "null", "None"})
"""Words that are part of the language and so can never be field names."""

CONSTANTS: Final[dict[str, Scalar]] = {
    "true": True, "True": True, "false": False, "False": False, "null": None, "None": None,
}
"""The keywords that are literals, and their values."""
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
        return _Token("keyword", word, CONSTANTS.get(word), pos)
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
            keyword = self._is("keyword") and self.token.text not in CONSTANTS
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
        if token.kind in ("string", "number") or (token.kind == "keyword" and token.text in CONSTANTS):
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
