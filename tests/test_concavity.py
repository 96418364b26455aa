"""The concavity claim (the paper's Assumption 2), checked numerically: every predicate the
spec reader accepts is concave in the stacked states, as built into the barrier.

For each accepted spec used by the tests (specs/*.toml, tests/specs/*.toml and every TOML
string in tests/*.py that parses), each term's h_j (``AgentBarrier.h_function``, after predicate_form and
smoothing) and the raw predicate (``rhs - lhs``, exact norms, as the robustness monitor
evaluates it) must satisfy, on random pairs in the analysis domain,

    h(l a + (1 - l) b) >= l h(a) + (1 - l) h(b) - 1e-9 (1 + |h(a)| + |h(b)|).

A negative control shows the check fails on a convex function.
"""

from __future__ import annotations

import ast
import zlib
from pathlib import Path

import numpy as np
import pytest

from builds import build_fixed
from tfcbf_gen.errors import SpecError
from tfcbf_gen.report.robustness import _Samples, predicate_robustness
from tfcbf_gen.spec.load import parse_spec
from tfcbf_gen.lang.syntax import Always, Eventually, Until

ROOT = Path(__file__).resolve().parent.parent
PAIRS = 300


def accepted_specs() -> list[tuple[str, str]]:
    files = sorted(ROOT.glob("specs/*.toml")) + sorted(ROOT.glob("tests/specs/*.toml"))
    found = [(str(p.relative_to(ROOT)), p.read_text()) for p in files]
    for path in sorted((ROOT / "tests").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                    and "[[agents]]" in node.value:
                found.append((f"{path.name}:{node.lineno}", node.value))
    import cbuild
    found.append(("cbuild.small_team_spec", cbuild.small_team_spec("concavity_team")))
    out = []
    for where, text in found:
        try:
            parse_spec(text, "concavity.toml")
        except SpecError:
            continue
        out.append((where, text))
    return out


SPECS = accepted_specs()


def midpoint_violation(fn, lo, hi, rng, shared=()) -> float:
    """Largest ``l h(a) + (1-l) h(b) - h(l a + (1-l) b)`` beyond the tolerance (<= 0: ok).
    ``shared``: state indices that a pair shares (a unicycle's heading: its barrier is
    concave in the control point q = p + l (cos theta, sin theta), and with one theta the
    midpoint of two states is the midpoint of their control points, docs/method.md §8.1)."""
    worst = -np.inf
    for _ in range(PAIRS):
        a, b = rng.uniform(lo, hi), rng.uniform(lo, hi)
        b[list(shared)] = a[list(shared)]
        lam = rng.uniform(0.05, 0.95)
        ha, hb, hm = fn(a), fn(b), fn(lam * a + (1 - lam) * b)
        tol = 1e-9 * (1 + np.abs(ha) + np.abs(hb))
        worst = max(worst, float(np.max(lam * ha + (1 - lam) * hb - hm - tol)))
    return worst


def _headings(spec, agents) -> list[int]:
    """Indices of the unicycles' headings in the stacked states of ``agents``."""
    out, off = [], 0
    for name in agents:
        model = spec.agent(name).model
        if model.kind == "unicycle":
            out.append(off + 2)
        off += model.n
    return out


def _box(spec, agents):
    """Sampling box of the stacked states of ``agents``: positions in the analysis domain,
    other states in [-4, 4]."""
    an = spec.analysis
    lo, hi = [], []
    for name in agents:
        model = spec.agent(name).model
        pos = set(dict(model.outputs).get("p", ()))
        for i in range(model.n):
            if i in pos and len(pos) == len(an.domain_lower):
                k = sorted(pos).index(i)
                lo.append(an.domain_lower[k]), hi.append(an.domain_upper[k])
            else:
                lo.append(-4.0), hi.append(4.0)
    return np.array(lo), np.array(hi)


def _predicates(task):
    for op in task.operators:
        parts = (op.left, op.right) if isinstance(op, Until) else (op.psi,)
        assert isinstance(op, (Always, Eventually, Until))
        for psi in parts:
            yield from psi


def test_the_collection_finds_the_specs():
    names = [w for w, _ in SPECS]
    assert "specs/paper_example.toml" in names and "cbuild.small_team_spec" in names
    assert any(n.startswith("test_references.py") for n in names)
    assert len(SPECS) >= 8, names


@pytest.mark.parametrize("where, text", SPECS, ids=[w for w, _ in SPECS])
def test_every_accepted_predicate_is_concave(where, text, tmp_path):
    spec = parse_spec(text, str(tmp_path / "c.toml"))
    rng = np.random.default_rng(zlib.crc32(where.encode()))
    design = build_fixed(spec)
    for ab in design.agents:
        lo, hi = _box(spec, ab.neighbours)
        shared = _headings(spec, ab.neighbours)
        for j in range(ab.p):
            fn = lambda xb, j=j: float(np.asarray(ab.h_function(xb)).ravel()[j])  # noqa: E731
            v = midpoint_violation(fn, lo, hi, rng, shared)
            assert v <= 0, f"{where}: agent {ab.agent.name}, h_{j + 1} = " \
                           f"{ab.terms[j].h_text} is not concave (violation {v:.3g})"
        names = [a.name for a in spec.agents]
        sizes = [a.model.n for a in spec.agents]
        lo_all, hi_all = _box(spec, names)
        cuts = np.cumsum([0] + sizes)
        consts = {k: np.asarray(v, dtype=float) for k, v in spec.constants}
        for pred in _predicates(ab.agent.task):
            def raw(x, pred=pred):
                states = {n: x[None, cuts[i]:cuts[i + 1]] for i, n in enumerate(names)}
                s = _Samples(np.zeros(1), states, consts, 0.0, ab.agent, spec)
                return predicate_robustness(pred, s)
            v = midpoint_violation(raw, lo_all, hi_all, rng)
            assert v <= 0, f"{where}: agent {ab.agent.name}: a predicate is not concave ({v:.3g})"


def test_negative_control_a_convex_function_fails():
    rng = np.random.default_rng(0)
    lo, hi = -np.ones(2), np.ones(2)
    assert midpoint_violation(lambda x: float(x @ x), lo, hi, rng) > 0
    assert midpoint_violation(lambda x: -float(x @ x), lo, hi, rng) <= 0
