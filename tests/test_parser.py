"""The task parser and the printer: round trips, refusals with their locations, hostile input."""

from __future__ import annotations

import time

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tfcbf_gen.errors import SpecError
from tfcbf_gen.lang.parser import MAX_DEPTH, MAX_TEXT, MAX_TREE_DEPTH, parse_expr, parse_task
from tfcbf_gen.lang.printer import to_text
from tfcbf_gen.lang.syntax import (FUNCTIONS, RESERVED, AgentRef, Always, BinOp, Call,
                                   Eventually, Index, Interval, Name, Neg, Num, Predicate, Task,
                                   Until, Vector)

WHERE = "agents[0].task"

# ------------------------------------------------------------------------- random trees

_REFUSED_WORDS = {"not", "or", "and", "implies"}
names = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,6}", fullmatch=True).filter(
    lambda s: s not in RESERVED and s not in _REFUSED_WORDS)
numbers = st.floats(min_value=0.0, allow_nan=False, allow_infinity=False)


def _leaves():
    return st.one_of(
        st.builds(Num, numbers),
        st.builds(Name, names),
        st.builds(AgentRef, names, names),
    )


def _extend(children):
    calls = st.sampled_from(sorted(FUNCTIONS)).flatmap(
        lambda f: st.builds(Call, st.just(f),
                            st.tuples(*[children] * FUNCTIONS[f])))
    return st.one_of(
        st.builds(Index, children, st.integers(min_value=0, max_value=99)),
        st.builds(Vector, st.lists(children, min_size=1, max_size=3).map(tuple)),
        st.builds(Neg, children),
        st.builds(BinOp, st.sampled_from(["+", "-", "*", "/", "^"]), children, children),
        calls,
    )


exprs = st.recursive(_leaves(), _extend, max_leaves=10)


def depth(node) -> int:
    """Height of an expression tree (a generous stand-in for the parser's nesting count)."""
    if isinstance(node, (Num, Name, AgentRef)):
        return 1
    if isinstance(node, Index):
        return 1 + depth(node.base)
    if isinstance(node, Neg):
        return 1 + depth(node.operand)
    if isinstance(node, BinOp):
        return 1 + max(depth(node.left), depth(node.right))
    return 1 + max(depth(a) for a in (node.args if isinstance(node, Call) else node.items))


predicates = st.builds(Predicate, exprs, st.sampled_from(["<=", ">="]), exprs)
psis = st.lists(predicates, min_size=1, max_size=3).map(tuple)
intervals = st.builds(Interval, numbers, numbers)
operators = st.one_of(
    st.builds(Always, intervals, psis),
    st.builds(Eventually, intervals, psis),
    st.builds(Until, psis, intervals, psis),
)
tasks = st.builds(Task, st.lists(operators, min_size=1, max_size=3).map(tuple))


def _task_depth(task: Task) -> int:
    preds = []
    for op in task.operators:
        preds += list(op.left + op.right) if isinstance(op, Until) else list(op.psi)
    return max(max(depth(p.lhs), depth(p.rhs)) for p in preds)


ROUND_TRIP = settings(max_examples=300, deadline=None,
                      suppress_health_check=[HealthCheck.too_slow])


@ROUND_TRIP
@given(exprs)
def test_expression_round_trip(e):
    assume(depth(e) <= 30)
    text = to_text(e)
    back = parse_expr(text, "w")
    assert back == e, text
    assert to_text(back) == text


@ROUND_TRIP
@given(tasks)
def test_task_round_trip(t):
    assume(_task_depth(t) <= 30)
    text = to_text(t)
    back = parse_task(text, "w")
    assert back == t, text
    assert to_text(back) == text  # printing is idempotent
    assert to_text(parse_task(to_text(back), "w")) == text


@settings(max_examples=200, deadline=None)
@given(numbers)
def test_numbers_print_exactly(x):
    """Every finite non-negative double reads back bit for bit."""
    assert parse_expr(to_text(Num(x)), "w") == Num(x)


def test_spans_do_not_take_part_in_equality():
    t1 = parse_task("G[0,1](a <= b)", "w")
    t2 = parse_task("G [ 0 , 1 ] (  a<=b )", "w")
    assert t1 == t2
    assert t1.operators[0].span != t2.operators[0].span


# --------------------------------------------------------------------- hand-written cases


a, b, c, d = Name("a"), Name("b"), Name("c"), Name("d")


@pytest.mark.parametrize("text, tree, canonical", [
    ("a^b^c", BinOp("^", a, BinOp("^", b, c)), "a^b^c"),
    ("(a^b)^c", BinOp("^", BinOp("^", a, b), c), "(a^b)^c"),
    ("a^-b", BinOp("^", a, Neg(b)), "a^-b"),
    ("a^-b^c", BinOp("^", a, Neg(BinOp("^", b, c))), "a^-b^c"),
    ("-a^b", Neg(BinOp("^", a, b)), "-a^b"),
    ("(-a)^b", BinOp("^", Neg(a), b), "(-a)^b"),
    ("---a", Neg(Neg(Neg(a))), "---a"),
    ("- - a", Neg(Neg(a)), "--a"),
    ("a - -b", BinOp("-", a, Neg(b)), "a - -b"),
    ("a - (b - c)", BinOp("-", a, BinOp("-", b, c)), "a - (b - c)"),
    ("(a - b) - c", BinOp("-", BinOp("-", a, b), c), "a - b - c"),
    ("a - b + c", BinOp("+", BinOp("-", a, b), c), "a - b + c"),
    ("a / (b * c)", BinOp("/", a, BinOp("*", b, c)), "a / (b * c)"),
    ("a / b * c", BinOp("*", BinOp("/", a, b), c), "a / b * c"),
    ("-(a * b)", Neg(BinOp("*", a, b)), "-(a * b)"),
    ("-a * b", BinOp("*", Neg(a), b), "-a * b"),
    ("(a + b)[0]", Index(BinOp("+", a, b), 0), "(a + b)[0]"),
    ("(-a)[1]", Index(Neg(a), 1), "(-a)[1]"),
    ("-a[1]", Neg(Index(a, 1)), "-a[1]"),
    ("r1.p[0][1]", Index(Index(AgentRef("r1", "p"), 0), 1), "r1.p[0][1]"),
    ("[a, b][1]", Index(Vector((a, b)), 1), "[a, b][1]"),
    ("norm(r1.p - [1.5, 2])", Call("norm", (BinOp("-", AgentRef("r1", "p"),
                                                 Vector((Num(1.5), Num(2.0)))),)),
     "norm(r1.p - [1.5, 2])"),
    ("dot(a,b)", Call("dot", (a, b)), "dot(a, b)"),
    ("2.50e1", Num(25.0), "25"),
    (".5", Num(0.5), "0.5"),
    ("1e-7", Num(1e-7), "1e-07"),
    ("((a))", a, "a"),
])
def test_tricky_expressions(text, tree, canonical):
    assert parse_expr(text, "w") == tree
    assert to_text(tree) == canonical
    assert parse_expr(canonical, "w") == tree


@pytest.mark.parametrize("text, canonical", [
    ("G[0,1]((a <= b) & c >= d)", "G[0,1](a <= b & c >= d)"),
    ("G[0,1](((a <= b)))", "G[0,1](a <= b)"),
    ("G[0,1]((a <= b & (c <= d)) & (a >= 1))", "G[0,1](a <= b & c <= d & a >= 1)"),
    ("G[0,1]((a) <= (b))", "G[0,1](a <= b)"),
    ("G[0,1]((a + b) * c <= d)", "G[0,1]((a + b) * c <= d)"),
    ("((a <= b)) U[0,1] ((c <= d) & a <= 1)", "(a <= b) U[0,1] (c <= d & a <= 1)"),
    ("(norm(a) <= b) U[2.5,3] (c <= d)", "(norm(a) <= b) U[2.5,3] (c <= d)"),
    ("\n G [ 15 , 90 ] ( norm( r1.p + g1 - r2.p ) <= 2 )\n & F[50,90](r1.x[2] >= 0)\n",
     "G[15,90](norm(r1.p + g1 - r2.p) <= 2) & F[50,90](r1.x[2] >= 0)"),
])
def test_tricky_tasks(text, canonical):
    t = parse_task(text, "w")
    assert to_text(t) == canonical
    assert parse_task(canonical, "w") == t


def test_groups_flatten_into_one_conjunction():
    t = parse_task("G[0,1]((a <= b & (c <= d)) & a >= 1)", "w")
    (op,) = t.operators
    assert isinstance(op, Always)
    assert [p.op for p in op.psi] == ["<=", "<=", ">="]


def test_until_structure():
    (op,) = parse_task("(a <= b & c <= d) U[1,2] (a >= 0)", "w").operators
    assert isinstance(op, Until)
    assert len(op.left) == 2 and len(op.right) == 1
    assert op.interval == Interval(1.0, 2.0)


# ------------------------------------------------------------------------------ refusals


def refused(text: str, fragment: str, col: int, line: int = 1, carets: int | None = None,
            parse=parse_task) -> SpecError:
    """Assert that ``text`` is refused with ``fragment`` at ``line``:``col`` and that the
    caret excerpt puts its first '^' under that column."""
    with pytest.raises(SpecError) as info:
        parse(text, WHERE)
    err = info.value
    assert fragment in err.what, err.what
    loc = err.location
    assert loc.path == WHERE
    assert loc.text == text
    assert loc.line_col() == (line, col), err.render("f.toml")
    rendered = err.render("f.toml")
    head, src, caret = rendered.split("\n")
    assert head == f"f.toml: error: {WHERE}: line {line}, column {col}: {err.what}"
    assert src == "    " + text.split("\n")[line - 1].replace("\t", " ")
    assert caret.index("^") == 4 + col - 1
    if carets is not None:
        assert caret.strip() == "^" * carets
    return err


NEG = "negation is outside the supported STL fragment"
OR = "disjunction is outside the supported STL fragment"
IMPL = "implication is outside the supported STL fragment"
NESTED = "nested temporal operators are outside the supported STL fragment"


@pytest.mark.parametrize("text, col, carets", [
    ("G[0,1](!(a <= b))", 8, 1),
    ("G[0,1](~a <= b)", 8, 1),
    ("G[0,1](not a <= b)", 8, 3),
    ("G[0,1](a <= b & !(c <= d))", 17, 1),
])
def test_negation_refused(text, col, carets):
    refused(text, NEG, col, carets=carets)


@pytest.mark.parametrize("text, col, carets", [
    ("G[0,1](a <= b | c <= d)", 15, 1),
    ("G[0,1](a <= b || c <= d)", 15, 2),
    ("G[0,1](a <= b or c <= d)", 15, 2),
    ("G[0,1](a <= b) | F[0,1](a <= b)", 16, 1),
    ("G[0,1](a<=b & (c <= d | e<=f))", 23, 1),
])
def test_disjunction_refused(text, col, carets):
    refused(text, OR, col, carets=carets)


@pytest.mark.parametrize("text, col, carets", [
    ("G[0,1](a <= b -> c <= d)", 15, 2),
    ("G[0,1](a <= b => c <= d)", 15, 2),
    ("G[0,1](a <= b implies c <= d)", 15, 7),
])
def test_implication_refused(text, col, carets):
    refused(text, IMPL, col, carets=carets)


def test_equivalence_refused():
    refused("G[0,1](a <-> b)", "equivalence is outside the supported STL fragment", 10, carets=3)


@pytest.mark.parametrize("text, col", [
    ("G[0,1](G[0,1](a <= b))", 8),  # inside G
    ("F[0,1](G[0,1](a <= b))", 8),  # inside F
    ("G[0,1](F[0,1](a <= b))", 8),
    ("G[0,1](a <= b & F[2,3](a <= b))", 17),
    ("G[0,1](((F[0,1](a <= b))))", 10),
    ("(G[0,1](a <= b)) U[0,1] (a <= b)", 2),  # inside the left operand of until
    ("(a <= b) U[0,1] (F[0,1](a <= b))", 18),  # inside the right operand
    ("G[0,1](norm(G[0,1](a)) <= b)", 13),  # inside a function call
    ("G[0,1](a <= sqrt(F[0,1](a <= 1)))", 18),
])
def test_nested_temporal_refused(text, col):
    refused(text, NESTED, col)


def test_open_interval_refused():
    refused("G(0,1)(a <= b)", "open intervals are not supported", 2)
    refused("F(0,1)(a <= b)", "write F[a,b] with a closed interval", 2)


def test_half_open_interval_refused():
    refused("G[0,1)(a <= b)", "half-open intervals are not supported", 6)
    refused("(a <= b) U[0,1) (a <= b)", "half-open intervals are not supported", 15)


@pytest.mark.parametrize("text, fragment, col, carets", [
    ("G[0,1](a < b)", "strict inequalities are not supported", 10, 1),
    ("G[0,1](a > b)", "strict inequalities are not supported", 10, 1),
    ("G[0,1](a == b)", "equality predicates are not supported", 10, 2),
    ("G[0,1](a = b)", "'=' is not an operator", 10, 1),
    ("G[0,1](a != b)", "'!=' is outside the supported STL fragment", 10, 2),
])
def test_strict_and_equality_refused(text, fragment, col, carets):
    refused(text, fragment, col, carets=carets)


@pytest.mark.parametrize("text, col", [
    ("G[0,1](a <= b <= c)", 15),
    ("G[0,1](a <= b >= c)", 15),
    ("G[0,1](a >= b < c)", 15),
    ("G[0,1](0 <= norm(r1.p) <= 2)", 24),
])
def test_chained_comparison_refused(text, col):
    refused(text, "chained comparisons are not supported", col)


def test_chained_comparison_on_second_line():
    refused("G[0,1](a <= b\n & c <= d <= e)", "chained comparisons", 11, line=2)


@pytest.mark.parametrize("text, col", [
    ("a <= b", 1),
    ("norm(r1.p) <= 2", 1),
    ("G[0,1](a <= b) & a <= b", 18),
])
def test_predicate_outside_temporal_operator_refused(text, col):
    refused(text, "a predicate must sit inside one", col)


def test_parenthesised_predicate_at_task_level_refused():
    refused("(a <= b)", "must be the left operand of until", 9)
    refused("(a <= b) & G[0,1](a <= b)", "must be the left operand of until", 10)


@pytest.mark.parametrize("text, col", [("", 1), ("   ", 4), ("\n\n", 1)])
def test_empty_task_refused(text, col):
    line = text.count("\n") + 1
    refused(text, "the task is empty", col, line=line)


def test_empty_expression_refused():
    refused("  ", "the expression is empty", 3, parse=parse_expr)


@pytest.mark.parametrize("text, fragment, col", [
    ("G[0,1](a <= b) x", "unexpected 'x' after a complete formula", 16),
    ("G[0,1](a <= b))", "unexpected ')' after a complete formula", 15),
    ("G[0,1](a <= b) G[0,1](a <= b)", "unexpected 'G' after a complete formula", 16),
    ("G[0,1](a <= b) &", "expected a temporal operator after '&'", 17),
])
def test_trailing_garbage_refused(text, fragment, col):
    refused(text, fragment, col)


def test_trailing_garbage_in_expression_refused():
    refused("a + b c", "unexpected 'c' after a complete formula", 7, parse=parse_expr)


@pytest.mark.parametrize("char, col", [("$", 13), ("'", 13), ('"', 13), ("@", 13), ("#", 13),
                                       (";", 13), ("{", 13), ("é", 13), ("\x00", 13)])
def test_unknown_character_refused(char, col):
    err = refused(f"G[0,1](a <= {char})", f"unexpected character {char!r}", col)
    assert err.location.end == err.location.start + 1


def test_double_star_refused():
    refused("G[0,1](a ** 2 <= b)", "powers are written with '^'", 10, carets=2)


@pytest.mark.parametrize("text, col", [
    ("G[0,1](r1.p[1.5] <= b)", 13),
    ("G[0,1](r1.p[-1] <= b)", 13),
    ("G[0,1](r1.p[i] <= b)", 13),
    ("G[0,1](r1.p[1e0] <= b)", 13),
])
def test_bad_index_refused(text, col):
    refused(text, "an index must be a non-negative integer literal", col)


@pytest.mark.parametrize("text, fragment, col", [
    ("G[0,1](+a <= b)", "unary '+' is not supported", 8),
    ("G[0,1](a <= b) && F[0,1](a <= b)", "write a conjunction as a single '&'", 16),
    ("G[0,1](a <= b) and F[0,1](a <= b)", "write a conjunction as '&'", 16),
    ("U[0,1](a <= b)", "until needs a left operand", 1),
    ("G[0,1](a)", "expected '<=' or '>=' after the expression", 9),
    ("G[1](a <= b)", "expected ',' between the interval bounds, found ']'", 4),
    ("G[a,b](a <= b)", "expected a number as the start of the interval of G", 3),
    ("G[-1,1](a <= b)", "expected a number as the start of the interval of G", 3),
    ("G[0,1]a <= b", "expected '(' after G[a,b], found 'a'", 7),
    ("G[0,1](r1. <= b)", "expected an output name after 'r1.'", 12),
    ("G[0,1](1e999 <= b)", "number out of range", 8),
    ("G[0,1](norm(a <= b)", "expected ')' to close the call of norm, found '<='", 15),
    ("G[0,1](a <= b", "expected ')' to close G[a,b](...), found the end of the text", 14),
])
def test_other_syntax_errors(text, fragment, col):
    refused(text, fragment, col)


# ------------------------------------------------------------------------ hostile input


def _timed_refusal(text: str, fragment: str, record_property, parse=parse_task) -> float:
    t0 = time.perf_counter()
    with pytest.raises(SpecError) as info:
        parse(text, WHERE)
    elapsed = time.perf_counter() - t0
    record_property("seconds", elapsed)
    print(f"{len(text)} characters refused in {elapsed:.3f} s")
    assert fragment in info.value.what
    return elapsed


def test_hundred_thousand_parentheses(record_property):
    text = "G[0,1](" + "(" * 100_000 + "a" + ")" * 100_000 + " <= 1)"
    _timed_refusal(text, f"the limit is {MAX_TEXT}", record_property)


def test_deep_parentheses_within_the_size_limit(record_property):
    n = 30_000
    _timed_refusal("G[0,1](" + "(" * n + "a" + ")" * n + " <= 1)",
                   f"nesting deeper than {MAX_DEPTH} levels", record_property)
    _timed_refusal("G[0,1](" + "(" * n + "a <= 1" + ")" * n + ")",
                   f"nesting deeper than {MAX_DEPTH} levels", record_property)
    _timed_refusal("G[0,1](" + "(" * 60_000, f"nesting deeper than {MAX_DEPTH} levels",
                   record_property)
    _timed_refusal("(" * 60_000 + "a", f"nesting deeper than {MAX_DEPTH} levels",
                   record_property, parse=parse_expr)


def test_ten_megabyte_formula(record_property):
    text = "G[0,1](" + "a + " * 2_500_000 + "a <= 1)"
    assert len(text) > 10_000_000
    _timed_refusal(text, f"the limit is {MAX_TEXT}", record_property)
    _timed_refusal("a" * 10_000_000, f"the limit is {MAX_TEXT}", record_property,
                   parse=parse_expr)


def test_three_thousand_term_sum(record_property):
    text = "G[0,1](" + " + ".join(["r1.p[0]"] * 3000) + " <= 1)"
    assert len(text) < MAX_TEXT
    _timed_refusal(text, f"more than {MAX_TREE_DEPTH} levels deep", record_property)
    _timed_refusal("*".join(["a"] * 30_000), f"more than {MAX_TREE_DEPTH} levels deep",
                   record_property, parse=parse_expr)
    _timed_refusal("a" + "[0]" * 20_000, f"more than {MAX_TREE_DEPTH} levels deep",
                   record_property, parse=parse_expr)


def test_moderate_sum_is_accepted():
    text = "G[0,1](" + " + ".join(["a"] * 150) + " <= 1)"
    (op,) = parse_task(text, WHERE).operators
    assert to_text(op) == text


def test_deep_unary_minus(record_property):
    _timed_refusal("G[0,1](" + "-" * 60_000 + "a <= 1)", f"nesting deeper than {MAX_DEPTH}",
                   record_property)
    _timed_refusal("G[0,1](" + "a^" * 20_000 + "a <= 1)", f"nesting deeper than {MAX_DEPTH}",
                   record_property)
    _timed_refusal("G[0,1](" + "norm(" * 10_000 + "a" + ")" * 10_000 + " <= 1)",
                   f"nesting deeper than {MAX_DEPTH}", record_property)
    _timed_refusal("G[0,1](" + "[" * 60_000, f"nesting deeper than {MAX_DEPTH}",
                   record_property)


def test_deep_predicate_groups(record_property):
    """Nested groups of predicates: each level is found in one pass (no quadratic rescans)."""
    text = "G[0,1](" + "(" * 62 + "a" + "+a" * 32_000 + " <= 1" + ")" * 62 + ")"
    _timed_refusal(text, f"more than {MAX_TREE_DEPTH} levels deep", record_property)
    ok = "G[0,1](" + "(" * 60 + "a <= 1" + " & a <= 1" * 5000 + ")" * 60 + ")"
    (op,) = parse_task(ok, WHERE).operators
    assert len(op.psi) == 5001


def test_many_conjuncts_are_fine():
    text = " & ".join(["G[0,1](a <= 1)"] * 2000)
    assert len(parse_task(text, WHERE).operators) == 2000
