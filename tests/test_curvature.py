"""Shapes and DCP-style curvature of expressions (the paper's Assumption 2 check)."""

from __future__ import annotations

import numpy as np
import pytest

from tfcbf_gen.errors import SpecError
from tfcbf_gen.lang.curvature import Curvature, Scope, analyse
from tfcbf_gen.lang.parser import parse_expr
from tfcbf_gen.spec.load import parse_spec

CONST, AFFINE, CONVEX, CONCAVE, UNKNOWN = (Curvature.CONST, Curvature.AFFINE, Curvature.CONVEX,
                                           Curvature.CONCAVE, Curvature.UNKNOWN)

AGENTS = {"r1": {"p": 2, "x": 3, "theta": 0}, "r2": {"p": 2, "x": 3, "theta": 0}}
CONSTANTS = {"g1": np.array([0.8, 0.0]), "g2": np.array([1.0, 2.0]), "c": np.asarray(2.0),
             "m": np.asarray(-3.0), "z": np.asarray(0.0)}


def info(text: str):
    scope = Scope("w", text, constants=CONSTANTS, agents=AGENTS)
    return analyse(parse_expr(text, "w"), scope)


def curvature(text: str) -> Curvature:
    return info(text).curvature


@pytest.mark.parametrize("text", [
    "r1.p[0]", "r1.theta", "r1.x[2]", "-r1.p[0]", "r1.p[0] + 2 * r1.x[1] - 3",
    "r1.p[0] / 4", "c * r1.p[1] - m", "(r1.p - r2.p)[1]", "[r1.p[0], r1.x[2]][1]",
    "r1.p[0]^1", "dot(g1, r1.p)", "dot(r1.p - r2.p, [1, -2])", "dot([1, 2] * c, r1.p)",
    "r1.p[0] - (r1.p[1] - r2.p[0])",
])
def test_affine(text):
    assert curvature(text) is AFFINE


@pytest.mark.parametrize("text", [
    "r1.p - g1", "g1 - r1.p + r2.p", "2 * r1.p", "r1.p / -2", "[r1.p[0], 1]", "-r1.x",
    "g1 * r1.x[0]",  # a constant vector times an affine scalar
    "[1, -1] * r1.x[0]",
])
def test_affine_vectors(text):
    i = info(text)
    assert i.curvature is AFFINE and i.shape >= 2


@pytest.mark.parametrize("text", [
    "3", "c + 1", "norm(g1)", "sin(3)", "g1[0] * 5", "c^2", "m / c", "dot(g1, g2)",
    "sqrt(c)", "exp(g1)[0]", "r1.p[0]^0", "0 * norm(r1.p)", "z * sin(r1.x[2])",
])
def test_constant(text):
    i = info(text)
    assert i.curvature is CONST
    assert i.curvature.is_concave and i.curvature.is_convex


@pytest.mark.parametrize("text", [
    "norm(r1.p)", "norm(r1.p + g1 - r2.p)", "norm(r1.x[0])", "sumsq(r1.p - g1)",
    "sumsq(r1.p[0])", "r1.p[0]^2", "(r1.p[0] - r2.p[1] + 1)^2", "r1.x[2]^4",
    "dot(r1.p - g1, r1.p - g1)", "exp(norm(r1.p))", "exp(r1.p[0])", "exp(r1.p)[1]",
    "norm(r1.p) + r1.p[0]", "norm(r1.p) + sumsq(r2.p)", "2 * norm(r1.p)",
    "norm(r1.p) / c", "-(-norm(r1.p))", "norm(r1.p) * m * m",
    "norm(g1 * r1.x[0] - r2.p)", "[1, 2] * norm(r1.p)",
])
def test_convex(text):
    i = info(text)
    assert i.curvature is CONVEX
    assert not i.curvature.is_concave and i.curvature.is_convex


@pytest.mark.parametrize("text", [
    "2 - norm(r1.p)", "c - norm(r1.p + g1 - r2.p)", "-norm(r1.p)", "-sumsq(r1.p - r2.p)",
    "sqrt(4 - norm(r1.p))", "sqrt(r1.p[0])", "sqrt(sqrt(r1.p[0] + 1))", "log(r1.p[0])",
    "log(5 - norm(r1.p))", "sqrt(1 - sumsq(r1.p - r2.p))", "r1.p[0] - r1.p[1]^2",
    "log(sqrt(r1.p[0]))", "[1, 2] * -norm(r1.p)",
])
def test_concave(text):
    i = info(text)
    assert i.curvature is CONCAVE
    assert i.curvature.is_concave and not i.curvature.is_convex


@pytest.mark.parametrize("text, expected", [
    ("-2 * norm(r1.p)", CONCAVE),
    ("norm(r1.p) * -2", CONCAVE),
    ("m * norm(r1.p)", CONCAVE),  # m = -3 in [constants]
    ("norm(r1.p) * m", CONCAVE),
    ("norm(r1.p) / -2", CONCAVE),
    ("norm(r1.p) / m", CONCAVE),
    ("(1 - 3) * norm(r1.p)", CONCAVE),
    ("-1 * (2 - norm(r1.p))", CONVEX),
    ("m * sqrt(r1.p[0])", CONVEX),
    ("(2 - norm(r1.p)) / m", CONVEX),
    ("-exp(r1.p[0])", CONCAVE),
    ("g1[0] * norm(r1.p)", CONVEX),
    ("(g1[1] - 1) * norm(r1.p)", CONCAVE),
])
def test_scaling_by_a_constant_keeps_or_flips(text, expected):
    assert curvature(text) is expected


@pytest.mark.parametrize("text", [
    "r1.p[0] * r1.p[1]", "r1.p[0] * r2.p[0]", "r1.x[0] / r1.x[1]", "1 / r1.p[0]",
    "dot(r1.p, r2.p)", "dot(r1.p, r1.p + g1)",  # products of two non-constants
    "sin(r1.x[2])", "cos(r1.theta)", "sin(r1.p)[0]", "cos(norm(r1.p))",  # trigonometry
    "r1.x[0]^3", "r1.x[0]^0.5", "r1.x[0]^-1", "norm(r1.p)^2",
    "2^r1.x[0]", "c^r1.x[0]", "r1.x[0]^r1.x[1]",  # variable exponents
    "sqrt(norm(r1.p))", "log(norm(r1.p))", "exp(2 - norm(r1.p))",
    "norm(r1.p) - norm(r2.p)", "norm(norm(r1.p) + 1)", "sumsq(r1.p * r1.x[0])",
    "dot(g1, sin(r1.p))", "[1, -1] * norm(r1.p)",
])
def test_unknown(text):
    i = info(text)
    assert i.curvature is UNKNOWN
    assert not i.curvature.is_concave and not i.curvature.is_convex


@pytest.mark.parametrize("text, shape, agents", [
    ("r1.p", 2, {"r1"}), ("r1.x", 3, {"r1"}), ("r1.theta", 0, {"r1"}),
    ("norm(r1.p - r2.p)", 0, {"r1", "r2"}), ("g1", 2, set()), ("c", 0, set()),
    ("[r1.p[0], r2.p[1], 1]", 3, {"r1", "r2"}), ("sqrt(r1.p)", 2, {"r1"}),
    ("dot(g1, r2.p)", 0, {"r2"}), ("r1.p[1]", 0, {"r1"}),
])
def test_shapes_and_agents(text, shape, agents):
    i = info(text)
    assert i.shape == shape
    assert i.agents == frozenset(agents)


@pytest.mark.parametrize("text, fragment, span", [
    ("r1.p + 1", "cannot add a vector of 2 components and a scalar", (0, 8)),
    ("1 - r1.p", "cannot subtract a vector of 2 components from a scalar", (0, 8)),
    ("r1.p * r2.p", "'*' needs a scalar on one side; use dot(a, b)", (0, 11)),
    ("r1.x / r1.p", "the divisor must be a scalar", (7, 11)),
    ("r1.p[0] / (c - 2)", "division by zero", (11, 16)),
    ("r1.p^2", "'^' takes scalars; use sumsq(v)", (0, 6)),
    ("dot(r1.p, r1.x)", "dot() takes two vectors of the same size, got a vector of 2 "
                        "components and a vector of 3 components", (0, 15)),
    ("dot(r1.p[0], 1)", "dot() takes two vectors of the same size, got a scalar", (0, 15)),
    ("r1.p[2]", "index 2 is out of range for a vector of 2 components", (0, 7)),
    ("r1.theta[0]", "only vectors can be indexed; this is a scalar", (0, 11)),
    ("[r1.p, 1]", "vector components must be scalars", (1, 5)),
    ("r3.p", "unknown agent 'r3' (declared agents: r1, r2)", (0, 4)),
    ("r1.q", "agent 'r1' has no output 'q' (its outputs: p, theta, x)", (0, 4)),
    ("r1", "'r1' is an agent; use one of its outputs: r1.p, r1.theta, r1.x", (0, 2)),
    ("1 + g9", "unknown name 'g9'; known names: c, g1, g2, m, z", (4, 6)),
    ("abs(r1.p[0])", "unknown function 'abs' (available: cos, dot, exp, log, norm, sin, "
                     "sqrt, sumsq)", (0, 12)),
    ("norm(r1.p, r2.p)", "norm() takes 1 argument(s), got 2", (0, 16)),
    ("dot(r1.p)", "dot() takes 2 argument(s), got 1", (0, 9)),
])
def test_shape_and_name_errors(text, fragment, span):
    with pytest.raises(SpecError) as err:
        info(text)
    assert fragment in err.value.what
    loc = err.value.location
    assert (loc.start, loc.end) == span
    assert loc.text == text and loc.path == "w"


def test_join_rules():
    assert AFFINE.join(CONVEX) is CONVEX
    assert CONCAVE.join(AFFINE) is CONCAVE
    assert CONVEX.join(CONCAVE) is UNKNOWN
    assert CONST.join(UNKNOWN) is UNKNOWN
    assert CONVEX.join(CONVEX) is CONVEX
    assert CONVEX.negate() is CONCAVE and AFFINE.negate() is AFFINE and UNKNOWN.negate() is UNKNOWN


def test_state_variables_of_a_custom_model_are_affine():
    scope = Scope("w", "", variables={"px": 0, "py": 0}, constants={"k": np.asarray(-2.0)})
    assert analyse(parse_expr("k * px + py", "w"), scope).curvature is AFFINE
    assert analyse(parse_expr("cos(px) * k", "w"), scope).curvature is UNKNOWN


# ------------------------------------------------------------------ at the level of a spec

SPEC = """
name = "curv"
[time]
horizon = 10.0
dt = 0.5
[constants]
g1 = [0.8, 0.0]
[[agents]]
name = "r1"
model = "omnidirectional"
params = {{ R = 0.02, L = 0.2 }}
x0 = [0.0, 0.0, 0.0]
task = '''{task}'''
[[agents]]
name = "r2"
model = "single_integrator"
params = {{ dim = 2 }}
x0 = [1.0, 0.0]
task = "G[0,10](norm(r2.p - r1.p) <= 3)"
"""


def spec_with(task: str):
    return parse_spec(SPEC.format(task=task), "curv.toml")


def refused(task: str, fragment: str, col: int, carets: int | None = None) -> SpecError:
    with pytest.raises(SpecError) as info_:
        spec_with(task)
    err = info_.value
    assert fragment in err.what, err.what
    assert err.location.path == "agents[0].task"
    assert err.location.line_col() == (1, col)
    if carets is not None:
        assert err.location.end - err.location.start == carets
    return err


@pytest.mark.parametrize("task", [
    "G[0,10](norm(r1.p + g1 - r2.p) <= 2)",
    "G[0,10](2 >= norm(r1.p - r2.p))",
    "F[2,8](-norm(r1.p) >= -1)",
    "G[0,10](sumsq(r1.p - g1) <= 4 & r1.p[0] >= -5 & r1.x[2] <= 3)",
    "(sqrt(4 - norm(r1.p)) >= 0.5) U[1,5] (log(r1.p[0] + 10) >= 1)",
    "G[0,10](dot(g1, r1.p) <= 1 & exp(r1.p[1]) <= 3)",
    "G[0,10](norm(g1 * r1.x[2] - r2.p) <= 2)",
])
def test_concave_predicates_pass(task):
    spec = spec_with(task)
    assert spec.agent("r1").task_text == task


def test_neighbours_follow_the_predicates():
    assert spec_with("G[0,10](norm(r1.p) <= 2)").agent("r1").neighbours == ("r1",)
    assert spec_with("G[0,10](norm(r1.p - r2.p) <= 2)").agent("r1").neighbours == ("r1", "r2")


def test_norm_greater_than_refused():
    err = refused("G[0,10](norm(r1.p - r2.p) >= 1)", "is convex, not concave", 9, carets=22)
    assert "the predicate function h = norm(r1.p - r2.p) - 1" in err.what
    assert "Assumption 2" in err.what
    assert "outside of a ball" in err.what


def test_refusal_points_at_the_offending_predicate():
    task = "G[0,10](norm(r1.p) <= 2 & sumsq(r1.p - r2.p) >= 1)"
    err = refused(task, "is convex, not concave", 27)
    assert task[err.location.start:err.location.end] == "sumsq(r1.p - r2.p) >= 1"


@pytest.mark.parametrize("task, col", [
    ("G[0,10](sin(r1.x[2]) <= 1)", 9),
    ("F[0,10](r1.p[0] * r1.p[1] >= 1)", 9),
    ("G[0,10](norm(r1.p) <= 2) & F[1,2](cos(r1.x[2]) >= 0)", 35),
    ("G[0,10](2^r1.x[0] <= 5)", 9),
])
def test_unknown_curvature_refused(task, col):
    err = refused(task, "of unknown curvature, not concave", col)
    assert "Assumption 2" in err.what
    assert "Rewrite it with affine terms" in err.what


@pytest.mark.parametrize("task, col, carets", [
    ("G[0,10](r1.p <= 1)", 9, 4),
    ("G[0,10](1 >= r1.p - g1)", 14, 9),
    ("G[0,10](r1.p <= g1)", 9, 4),
    ("G[0,10](norm(r1.p) <= 1 & [r1.p[0], 1] >= 0)", 27, 12),
])
def test_vector_predicates_refused(task, col, carets):
    refused(task, "a predicate compares two scalars; this side is a vector", col, carets)


@pytest.mark.parametrize("task, col", [
    ("G[0,10](norm(r1.p) <= 1 & 1 <= 2)", 27),
    ("G[0,10](norm(r1.p) <= 1 & norm(g1) <= 2)", 27),
])
def test_constant_predicates_refused(task, col):
    refused(task, "the predicate does not depend on any agent's state", col)
