"""Tests of the catalog query language: parser, errors, semantics and the vectorised evaluator."""

from __future__ import annotations

import ast
import builtins
import inspect
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uwlpd.errors import QueryError, QuerySyntaxError, UnknownFieldError
from uwlpd.store import query as query_module
from uwlpd.store import query_syntax
from uwlpd.store.catalog import Catalog
from uwlpd.store.query import (
    MAX_DEPTH,
    MAX_LENGTH,
    And,
    Compare,
    Expr,
    In,
    Not,
    Or,
    compile_query,
    matches,
    parse,
)

# --- an independent reference evaluator -------------------------------------------------

_ORDERING: dict[str, Callable[[Any, Any], bool]] = {
    "<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
}


def _same_family(a: object, b: object) -> bool:
    """True when a and b may be compared at all: neither null, both bool or neither, both str or neither."""
    if a is None or b is None:
        return False
    return isinstance(a, bool) == isinstance(b, bool) and isinstance(a, str) == isinstance(b, str)


def ref_equal(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return _same_family(a, b) and bool(a == b)


def ref_compare(value: object, op: str, literal: object) -> bool:
    if op == "==":
        return ref_equal(value, literal)
    if op == "!=":
        return not ref_equal(value, literal)
    return _same_family(value, literal) and _ORDERING[op](value, literal)


def ref_eval(expr: Expr, row: Mapping[str, object]) -> bool:
    if isinstance(expr, Compare):
        return ref_compare(row.get(expr.field), expr.op, expr.value)
    if isinstance(expr, In):
        found = any(ref_equal(row.get(expr.field), v) for v in expr.values)
        return not found if expr.negated else found
    if isinstance(expr, Not):
        return not ref_eval(expr.operand, row)
    if isinstance(expr, And):
        return all(ref_eval(e, row) for e in expr.operands)
    assert isinstance(expr, Or)
    return any(ref_eval(e, row) for e in expr.operands)


# --- generated tables and expressions ---------------------------------------------------

FIELDS = ("a", "b", "c.d", "e_f2")
POOL: list[object] = [
    None, True, False, 0, 1, -1, 2, 60, 2**53, 2**53 + 1, 1.5, -1.5, 0.0, -0.0, 1.0, 60.0, 1e-3,
    "", "a", "b", "mug", "Mug", "60", "a\x00", "ü", "\\", "'\"", " true",
]
LITERAL_POOL = [v for v in POOL if not isinstance(v, float) or math.isfinite(v)]

literals = st.one_of(
    st.sampled_from(LITERAL_POOL),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=4),
)
cells = st.one_of(st.sampled_from([*POOL, math.nan]), literals)
rows = st.fixed_dictionaries({}, optional=dict.fromkeys(FIELDS, cells))
tables = st.lists(rows, max_size=25)

field_names = st.sampled_from(FIELDS)
comparisons = st.builds(Compare, field_names, st.sampled_from(["==", "!=", "<", "<=", ">", ">="]), literals)
memberships = st.builds(In, field_names, st.lists(literals, max_size=4).map(tuple), st.booleans())
expressions = st.recursive(
    comparisons | memberships,
    lambda kids: st.one_of(
        st.builds(Not, kids),
        st.builds(And, st.lists(kids, min_size=2, max_size=3).map(tuple)),
        st.builds(Or, st.lists(kids, min_size=2, max_size=3).map(tuple)),
    ),
    max_leaves=10,
)


def render_literal(value: object, draw: Callable[[Any], Any]) -> str:
    if value is None:
        return str(draw(st.sampled_from(["null", "None"])))
    if isinstance(value, bool):
        return str(draw(st.sampled_from(["true", "True"] if value else ["false", "False"])))
    if isinstance(value, (int, float)):
        return repr(value)
    assert isinstance(value, str)
    quote = draw(st.sampled_from(["'", '"']))
    escape_both = draw(st.booleans())
    body = value.replace("\\", "\\\\").replace(quote, "\\" + quote)
    if escape_both:
        other = "'" if quote == '"' else '"'
        body = body.replace(other, "\\" + other)
    return f"{quote}{body}{quote}"


def render_tokens(expr: Expr, draw: Callable[[Any], Any]) -> list[str]:
    """Tokens of ``expr``, with parentheses where needed and sometimes where not."""

    def child(sub: Expr, needed: bool) -> list[str]:
        toks = render_tokens(sub, draw)
        return ["(", *toks, ")"] if needed or draw(st.integers(0, 4)) == 0 else toks

    if isinstance(expr, Compare):
        return [expr.field, expr.op, render_literal(expr.value, draw)]
    if isinstance(expr, In):
        items: list[str] = []
        for i, value in enumerate(expr.values):
            items += ([","] if i else []) + [render_literal(value, draw)]
        return [expr.field, *(["not"] if expr.negated else []), "in", "[", *items, "]"]
    if isinstance(expr, Not):
        return ["not", *child(expr.operand, isinstance(expr.operand, (And, Or)))]
    word, inner = ("and", (And, Or)) if isinstance(expr, And) else ("or", (Or,))
    out: list[str] = []
    for i, sub in enumerate(expr.operands):
        out += ([word] if i else []) + child(sub, isinstance(sub, inner))
    return out


def _wordy(char: str) -> bool:
    return char.isalnum() or char in "_."


def render(expr: Expr, draw: Callable[[Any], Any]) -> str:
    """Expression text with random whitespace (none at all where the tokens allow it)."""
    tokens = render_tokens(expr, draw)
    text = str(draw(st.sampled_from(["", " ", "\n"])))
    for prev, tok in zip(["", *tokens], tokens, strict=False):
        glued = prev and not (_wordy(prev[-1]) and _wordy(tok[0]))
        if prev:
            text += str(draw(st.sampled_from(["", " ", "\t"] if glued else [" ", "  ", "\r\n", "\t "])))
        text += tok
    return text + str(draw(st.sampled_from(["", " ", "\n"])))


def _columns(table: list[dict[str, object]]) -> dict[str, list[Any]]:
    return {name: [row.get(name) for row in table] for name in FIELDS}


# --- property tests ---------------------------------------------------------------------


@settings(max_examples=1000, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table=tables, expr=expressions, data=st.data())
def test_evaluate_matches_brute_force(
    table: list[dict[str, object]], expr: Expr, data: st.DataObject
) -> None:
    text = render(expr, data.draw)
    query = compile_query(text, FIELDS)
    cache: dict[str, Any] = {}
    columns = _columns(table)
    mask = query.evaluate(columns, len(table), cache)
    expected = [ref_eval(expr, row) for row in table]
    assert mask.dtype == np.bool_ and mask.shape == (len(table),)
    assert mask.tolist() == expected, text
    assert query.evaluate(columns, len(table), cache).tolist() == expected  # warm cache
    assert [matches(query.expr, row) for row in table] == expected


@settings(max_examples=300, derandomize=True, deadline=None)
@given(expr=expressions, data=st.data())
def test_parse_render_round_trip(expr: Expr, data: st.DataObject) -> None:
    parsed = parse(render(expr, data.draw))
    assert parsed == expr
    assert repr(parsed) == repr(expr)  # also tells 1 from 1.0 from True


# --- hand-checked semantics -------------------------------------------------------------

TABLE: list[dict[str, Any]] = [
    {"trial_id": "t0", "source": "mug", "fill": 60, "ml": 150.0, "rendered": True, "note": "x",
     "quality.frames": 120},
    {"trial_id": "t1", "source": "cup", "fill": 0, "ml": None, "rendered": False, "quality.frames": 80},
    {"trial_id": "t2", "source": "bottle", "fill": 90, "ml": 12.5, "rendered": True},
    {"trial_id": "t3", "source": "Mug", "fill": 30, "ml": 0, "rendered": 1},
    {"trial_id": "t4", "source": "mug", "fill": 60.0, "rendered": None},
    {"trial_id": "t5", "fill": "60", "ml": -1500.0, "rendered": "true"},
]
ALL = ["t0", "t1", "t2", "t3", "t4", "t5"]


@pytest.mark.parametrize(
    ("expression", "expected"),
    [
        ('source == "mug"', ["t0", "t4"]),
        ("source == 'Mug'", ["t3"]),
        ('source != "mug"', ["t1", "t2", "t3", "t5"]),
        ('source < "cup"', ["t2", "t3"]),
        ('source >= "mug"', ["t0", "t4"]),
        ("fill == 60", ["t0", "t4"]),
        ('fill == "60"', ["t5"]),
        ("fill > 50", ["t0", "t2", "t4"]),
        ("fill <= 30", ["t1", "t3"]),
        ("fill >= 1e-3", ["t0", "t2", "t3", "t4"]),
        ("fill < 60.5", ["t0", "t1", "t3", "t4"]),
        ("ml == null", ["t1", "t4"]),
        ("ml != None", ["t0", "t2", "t3", "t5"]),
        ("ml < 100", ["t2", "t3", "t5"]),
        ("not ml < 100", ["t0", "t1", "t4"]),
        ("ml > -1.5", ["t0", "t2", "t3"]),
        ("ml == -1500", ["t5"]),
        ("ml == 0", ["t3"]),
        ("ml == false", []),
        ("rendered == true", ["t0", "t2"]),
        ("rendered == True", ["t0", "t2"]),
        ("rendered == 1", ["t3"]),
        ("rendered != true", ["t1", "t3", "t4", "t5"]),
        ("rendered > false", ["t0", "t2"]),
        ('rendered == "true"', ["t5"]),
        ("rendered < 2", ["t3"]),
        ("note == null", ["t1", "t2", "t3", "t4", "t5"]),
        ("quality.frames >= 100", ["t0"]),
        ("fill in [0, 90]", ["t1", "t2"]),
        ('fill in ["60", 30]', ["t3", "t5"]),
        ("fill not in [0, 90]", ["t0", "t3", "t4", "t5"]),
        ('source in ["mug", null]', ["t0", "t4", "t5"]),
        ("rendered in [true]", ["t0", "t2"]),
        ("source in []", []),
        ("source not in []", ALL),
        ('source == "cup" or source == "mug" and fill == 90', ["t1"]),
        ('(source == "cup" or source == "mug") and fill == 60', ["t0", "t4"]),
        ('not source == "cup" and fill < 50', ["t3"]),
        ('not (source == "cup" and fill < 50)', ["t0", "t2", "t3", "t4", "t5"]),
        ('not not source == "cup"', ["t1"]),
        ('source == "mug" or fill == "60" or ml == 0', ["t0", "t3", "t4", "t5"]),
    ],
)
def test_hand_checked_cases(expression: str, expected: list[str]) -> None:
    catalog = Catalog(TABLE)
    assert catalog.query(expression) == expected
    assert [r["trial_id"] for r in TABLE if matches(parse(expression), r)] == expected


def test_precedence_not_over_and_over_or() -> None:
    a, b, c = (Compare(name, "==", 1) for name in "abc")
    b2, c3 = Compare("b", "==", 2), Compare("c", "==", 3)
    assert parse("a == 1 or b == 2 and not c == 3") == Or((a, And((b2, Not(c3)))))
    assert parse("not a == 1 and b == 1 or c == 1") == Or((And((Not(a), b)), c))
    assert parse("a == 1 and (b == 1 or c == 1)") == And((a, Or((b, c))))
    assert parse("((a == 1))") == a


@pytest.mark.parametrize(
    ("literal", "value"),
    [
        ("1", 1), ("-1", -1), ("007", 7), ("1.5", 1.5), ("-1.5", -1.5), ("1e-3", 0.001), ("1E3", 1000.0),
        (".5", 0.5), ("2.", 2.0), ("true", True), ("True", True), ("false", False), ("False", False),
        ("null", None), ("None", None), ("'mug'", "mug"), ('"mug"', "mug"), ('""', ""),
        (r'"say \"hi\""', 'say "hi"'), (r"'it\'s'", "it's"), (r'"a\\b"', "a\\b"), (r"'\"'", '"'),
        ('"müg ∧ \u202e"', "müg ∧ \u202e"), ('"and or not"', "and or not"),
    ],
)
def test_literals(literal: str, value: object) -> None:
    expr = parse(f"x == {literal}")
    assert isinstance(expr, Compare)
    assert repr(expr.value) == repr(value)


def test_field_names_with_dots_and_fields_attribute() -> None:
    query = compile_query('quality.onset_frame >= 3 and color_camera.width == 640 and source == "mug"',
                          ["quality.onset_frame", "color_camera.width", "source", "fill"])
    assert query.fields == {"quality.onset_frame", "color_camera.width", "source"}


# --- errors and hostile input -----------------------------------------------------------


@pytest.mark.parametrize(
    ("expression", "position", "expected"),
    [
        ("fill >= 60; DROP TABLE x", 10, "a field name, literal, operator, parenthesis, bracket or comma"),
        ('__import__("os")', 10, "a comparison operator, 'in' or 'not in'"),
        ('source == "mug', 10, 'a closing "'),
        ("source == 'mug", 10, "a closing '"),
        ("(fill == 1", 10, "')'"),
        ("fill == 1)", 9, "'and', 'or' or the end of the expression"),
        ("((fill == 1)", 12, "')'"),
        ('source == "mug" ∧ fill > 1', 16, "ASCII text (other characters are allowed only inside quotes)"),
        ('source == "mug"\u200b', 15, "ASCII text (other characters are allowed only inside quotes)"),
        ('source\u202e == "mug"', 6, "ASCII text (other characters are allowed only inside quotes)"),
        ("fill > １", 7, "ASCII text (other characters are allowed only inside quotes)"),
        ("", 0, "an expression"),
        ("  \t\n", 4, "an expression"),
        ("fill >= ", 8, "a literal (string, number, true, false or null)"),
        ("== 3", 0, "a field name"),
        ("fill in [1, 2", 13, "',' or ']'"),
        ("fill in [1, 2,]", 14, "a literal (string, number, true, false or null)"),
        ("fill in 3", 8, "'['"),
        ("source == mug", 10, "a literal (string, number, true, false or null)"),
        ("fill = 3", 5, "a field name, literal, operator, parenthesis, bracket or comma"),
        ("fill not 3", 9, "'in' after 'not'"),
        ("fill", 4, "a comparison operator, 'in' or 'not in'"),
        ("in == 3", 0, "a field name"),
        ("fill == 1 and", 13, "a field name"),
        ("fill == 1 AND x == 2", 10, "'and', 'or' or the end of the expression"),
        (r"x == 'a\n'", 7, "one of \\\\, \\\" or \\' after a backslash"),
        ("x == 1e999", 5, "a finite number"),
        ("x == " + "9" * 5000, 5, "a shorter number"),
        ("x == 1 @ y", 7, "a field name, literal, operator, parenthesis, bracket or comma"),
    ],
)
def test_syntax_errors(expression: str, position: int, expected: str) -> None:
    with pytest.raises(QuerySyntaxError) as info:
        parse(expression)
    assert (info.value.position, info.value.expected) == (position, expected)
    assert info.value.expression == expression
    assert isinstance(info.value, QueryError) and isinstance(info.value, ValueError)


def test_error_messages_read_well() -> None:
    cases = {
        "x == 1 @ y": "unexpected character '@'",
        'source == "mug': "unterminated string",
        "(x == 1": "expected ')'",
        "x == 1)": "trailing input",
        "x >= ": "expected a literal",
        "x == 1 ∧ y == 2": "non-ASCII character U+2227 (LOGICAL AND)",
        "x = 1": "use '=='",
        "x == mug": 'strings need quotes: "mug"',
        "__import__('os')": "after field '__import__'",
        "liquid_rendered": "a bool field is tested with liquid_rendered == true",
        "a == 1 and liquid_rendered or b == 2": "liquid_rendered == true",
    }
    for expression, words in cases.items():
        with pytest.raises(QuerySyntaxError) as info:
            parse(expression)
        assert words in str(info.value), (expression, str(info.value))
        assert f"at position {info.value.position}" in str(info.value)


def test_error_shows_the_expression_safely() -> None:
    """Control characters are shown escaped, the pointer stays under the problem, long
    expressions are cut around it."""
    with pytest.raises(QuerySyntaxError) as info:
        parse('fill >= 60 and\x1b[2J\n @ x')
    _, shown, pointer = str(info.value).split("\n")
    assert "\x1b" not in str(info.value) and shown == "  fill >= 60 and\\x1b[2J\\n @ x"
    assert info.value.position == 14 and shown[pointer.index("^"):].startswith("\\x1b[2J")
    long = "a == 1 and " * 200 + "b === 2"
    with pytest.raises(QuerySyntaxError) as info:
        parse(long)
    _, shown, pointer = str(info.value).split("\n")
    assert len(shown) < 140 and shown.startswith("  ...") and shown[pointer.index("^")] == "="


def test_hostile_input_executes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def forbidden(*args: object, **kwargs: object) -> None:
        raise AssertionError("the query parser must never evaluate code")

    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    target = tmp_path / "pwned"
    hostile = [
        f"__import__('os').system('touch {target}')",
        f'source == "mug" or __import__("os").system("touch {target}")',
        f"fill >= 60; import os; os.system('touch {target}')",
        f"source == \"x\" + __import__('os').system('touch {target}')",
        "fill >= 60 -- ' OR 1=1",
        "source == \"mug\" UNION SELECT * FROM trials",
        "lambda: 0",
        "{}.__class__ == 1",
    ]
    for expression in hostile:
        with pytest.raises(QuerySyntaxError):
            compile_query(expression, ["source", "fill", "__import__"])
    assert not target.exists()


@pytest.mark.parametrize("module", [query_syntax, query_module])
def test_module_never_calls_eval_exec_or_compile(module: object) -> None:
    tree = ast.parse(inspect.getsource(module))  # type: ignore[arg-type]
    calls = [node.func for node in ast.walk(tree) if isinstance(node, ast.Call)]
    called = {func.id for func in calls if isinstance(func, ast.Name)}
    assert called and not called & {"eval", "exec", "compile", "__import__", "getattr", "open"}


def test_nesting_limit() -> None:
    assert parse("(" * MAX_DEPTH + "a == 1" + ")" * MAX_DEPTH) == Compare("a", "==", 1)
    with pytest.raises(QuerySyntaxError) as info:
        parse("(" * (MAX_DEPTH + 1) + "a == 1" + ")" * (MAX_DEPTH + 1))
    assert info.value.position == MAX_DEPTH and "nests more than" in str(info.value)
    with pytest.raises(QuerySyntaxError) as info:
        parse("not " * (MAX_DEPTH + 1) + "a == 1")
    assert info.value.position == 4 * MAX_DEPTH


def test_length_limit() -> None:
    long_ok = " or ".join(f"a == {i}" for i in range(800))
    assert len(long_ok) < MAX_LENGTH
    expr = parse(long_ok)
    assert isinstance(expr, Or) and len(expr.operands) == 800
    too_long = "a == 1" + " " * MAX_LENGTH
    with pytest.raises(QuerySyntaxError) as info:
        parse(too_long)
    assert info.value.position == MAX_LENGTH and "over the limit" in str(info.value)


def test_unknown_field_lists_fields_and_suggests_nearest() -> None:
    fields = ["trial_id", "source", "target", "fill", "motion"]
    with pytest.raises(UnknownFieldError) as info:
        compile_query('souce == "mug" and fill >= 60', fields)
    message = str(info.value)
    assert "'souce'" in message and "did you mean 'source'?" in message
    assert "fill, motion, source, target, trial_id" in message
    assert isinstance(info.value, QueryError) and isinstance(info.value, ValueError)
    with pytest.raises(UnknownFieldError) as info:
        compile_query("zzzzzz == 1", fields)
    assert "did you mean" not in str(info.value)


def test_unknown_field_through_catalog() -> None:
    with pytest.raises(UnknownFieldError, match="did you mean 'source'"):
        Catalog(TABLE).query("sourc == 'mug'")


# --- evaluate() contract ----------------------------------------------------------------


def test_evaluate_shape_dtype_and_empty_table() -> None:
    query = compile_query("a == 1", ["a"])
    mask = query.evaluate({"a": []}, 0, {})
    assert mask.dtype == np.bool_ and mask.shape == (0,)
    mask = query.evaluate({"a": [1, 1.0, True, None, "1"]}, 5, {})
    assert mask.tolist() == [True, True, False, False, False]


def test_evaluate_checks_columns() -> None:
    query = compile_query("a == 1", ["a"])
    with pytest.raises(UnknownFieldError):
        query.evaluate({"b": [1]}, 1, {})
    with pytest.raises(QueryError, match="2 values"):
        query.evaluate({"a": [1, 2]}, 3, {})


def test_cache_is_reused_and_refreshed() -> None:
    cache: dict[str, Any] = {}
    column: list[Any] = ["mug", "cup", None]
    query = compile_query('s == "mug"', ["s"])
    assert query.evaluate({"s": column}, 3, cache).tolist() == [True, False, False]
    entry = cache["query.column:s"]
    assert query.evaluate({"s": column}, 3, cache).tolist() == [True, False, False]
    assert cache["query.column:s"] is entry
    replaced: list[Any] = ["cup", "mug", "mug"]
    assert query.evaluate({"s": replaced}, 3, cache).tolist() == [False, True, True]


def test_unusual_column_values() -> None:
    values: Sequence[Any] = [math.nan, np.int64(3), np.float64(2.5), np.bool_(True), [1], 2**64, "3"]
    cache: dict[str, Any] = {}
    for text, expected in {
        "v == 3": [False, True, False, False, False, False, False],
        "v != 3": [True, False, True, True, True, True, True],
        "v > 2": [False, True, True, False, False, True, False],
        "v == true": [False, False, False, True, False, False, False],
        "v == 18446744073709551616": [False, False, False, False, False, True, False],
        "v < 18446744073709551615": [False, True, True, False, False, False, False],
    }.items():
        query = compile_query(text, ["v"])
        assert query.evaluate({"v": values}, len(values), cache).tolist() == expected, text
        assert [matches(query.expr, {"v": v}) for v in values] == expected, text
