r"""Step A's preparation of an agent's barrier terms, before any gamma parameter is chosen.

For agent ``k`` the terms of the lowered task (:mod:`tfcbf_gen.synthesis.lowering`) are
taken over the stacked state ``xbar_k`` of its neighbours, itself included
(:func:`stacked_symbols`; :func:`xbar_map` says how ``xbar_k`` is gathered from the team
state).  Each term ``j`` gets

* its predicate function ``h_j`` (:func:`predicate_expr`, docs/method.md §1.1);
* ``h_j(xbar_0)`` and ``r_j = sup h_j`` over the analysis box (:func:`domain_box`: positions
  limited by ``[analysis].domain``, a double integrator's velocities by ``v_max``, other
  states free), a concave maximisation (over the control point of a look-ahead agent, which
  the box reaches: the maximiser is found in ``q``);
* its ``t*``: the parts of an until share one ``t*`` (docs/method.md §2), and eventually
  terms that two agents share get one common ``t*`` (:func:`shared_eventually`,
  docs/method.md §7.2).

The result, a :class:`PreparedAgent`, is what the design stage chooses ``(gamma_0,
gamma_inf, l)`` for (:mod:`tfcbf_gen.design.auto`, :mod:`tfcbf_gen.design.fixed`) and what
:func:`tfcbf_gen.synthesis.barrier.build_agent` turns into ``H^k``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..errors import SpecError
from ..lang.expr import CasadiBackend, evaluate
from .lowering import Kind, Role, Term, lower
from .optim import maximise
from ..lang.printer import to_text
from ..spec.types import Agent, BarrierOptions, Spec
from ..spec.tasks import predicate_function
from ..lang.syntax import AgentRef, BinOp, Call, Name, Num, Predicate, children

SUP_H_LIMIT = 1e9  # largest sup h_j accepted (spec.RANGES are chosen against it)


# ------------------------------------------------------------------------------- building


def stacked_symbols(spec: Spec, names: tuple[str, ...], physical: bool = False):
    """A stacked SX state for ``names`` and a lookup for agent references into it: what
    the barriers see (the control point for ``p`` of a look-ahead agent), or with
    ``physical`` the outputs' own states (what a figure or a monitor judges)."""
    blocks, offsets, off = {}, [], 0
    xs = ca.SX.sym("xbar", sum(spec.agent(n).model.n for n in names))
    for n in names:
        model = spec.agent(n).model
        offsets.append(off)
        blocks[n] = (off, model)
        off += model.n
    consts = {k: ca.SX(np.asarray(v, dtype=float)) for k, v in spec.constants}

    def lookup(node):
        if isinstance(node, Name):
            return consts[node.name]
        start, model = blocks[node.agent]
        if physical:
            idx = model.output_indices(node.output)
            return xs[start + idx[0]] if len(idx) == 1 else ca.vertcat(*[xs[start + i]
                                                                          for i in idx])
        # the control point for p of a look-ahead model (docs/method.md §8)
        return model.control_output(node.output, xs[start:start + model.n])

    return xs, tuple(offsets), lookup


def _squared_form(pred: Predicate):
    """``norm(e) <= c`` (or ``c >= norm(e)``) as ``c^2 - sumsq(e)``; None if not that shape."""
    lhs, rhs = (pred.lhs, pred.rhs) if pred.op == "<=" else (pred.rhs, pred.lhs)
    if isinstance(lhs, Call) and lhs.func == "norm" and not _has_agent(rhs):
        return BinOp("-", BinOp("^", rhs, Num(2.0)), Call("sumsq", lhs.args))
    return None


def _has_agent(node) -> bool:
    if isinstance(node, AgentRef):
        return True
    return any(_has_agent(c) for c in children(node))


def predicate_expr(pred: Predicate, form: str):
    """The predicate function h as used by the barrier (docs/method.md §1.1)."""
    if form == "squared":
        sq = _squared_form(pred)
        if sq is not None:
            return sq
    return predicate_function(pred)


def _sup(h: ca.SX, xs: ca.SX, lower: np.ndarray, upper: np.ndarray, where: str, what: str):
    """max h over the box [lower, upper] (a concave maximisation)."""
    finite = np.isfinite(lower) & np.isfinite(upper)
    x0 = np.zeros(len(lower))
    x0[finite] = 0.5 * (lower[finite] + upper[finite])
    value, x, ok = maximise(h, xs, lower, upper, x0)
    if ok and math.isfinite(value) and value > SUP_H_LIMIT:
        raise SpecError(where, f"sup {what} over the analysis domain is {value:.3g}, above the "
                               f"limit {SUP_H_LIMIT:g} of the tool (it keeps gamma_0, rho(H) and "
                               "the QP data far from overflow); scale the predicate down, e.g. "
                               "divide both sides by a constant")
    if not ok or not math.isfinite(value):
        raise SpecError(where, f"cannot bound sup {what} over the analysis domain: the "
                               "maximisation did not converge (is it unbounded? positions are "
                               "limited by [analysis].domain, other states are free; a very "
                               "small barrier.smoothing also stalls it)")
    return value, x


def xbar_map(spec: Spec, names: tuple[str, ...]) -> list[int]:
    """Indices into the team state (agents stacked in spec order) of the stacked state of
    ``names``: how xbar_k is gathered from x, in Python, in the manifest and in C."""
    starts = np.cumsum([0] + [a.model.n for a in spec.agents])
    offset = {a.name: int(starts[i]) for i, a in enumerate(spec.agents)}
    return [offset[n] + i for n in names for i in range(spec.agent(n).model.n)]


def domain_box(spec: Spec, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = [], []
    for n in names:
        model = spec.agent(n).model
        l, h = np.full(model.n, -np.inf), np.full(model.n, np.inf)
        if "p" in dict(model.outputs):
            idx = list(model.output_indices("p"))
            l[idx], h[idx] = spec.analysis.domain_lower, spec.analysis.domain_upper
        if model.kind == "double_integrator":  # |v| <= v_max (the velocity row)
            idx = list(model.output_indices("v"))
            l[idx], h[idx] = -model.param("v_max"), model.param("v_max")
        lo.append(l)
        hi.append(h)
    return np.concatenate(lo), np.concatenate(hi)


def r_des_of(opts: BarrierOptions, j: int) -> float:
    """The desired robustness of term ``j`` (one number, or one per predicate)."""
    return opts.r_des[j] if isinstance(opts.r_des, tuple) else opts.r_des


@dataclass(frozen=True)
class PreparedAgent:
    """Step A before the gamma parameters: the terms, their predicate functions h_j over
    the stacked state xbar_k, the analysis box, h_j(xbar_0) and r_j = sup h_j."""

    names: tuple[str, ...]
    xs: ca.SX
    offsets: tuple[int, ...]
    own: slice
    terms: tuple[Term, ...]
    exprs: tuple
    hs: tuple
    h_function: ca.Function
    lower: np.ndarray
    upper: np.ndarray
    x0bar: np.ndarray
    h0: np.ndarray
    r: tuple[float, ...]


def prepare_agent(spec: Spec, agent: Agent, tstar_override: dict[int, float] | None = None
                  ) -> PreparedAgent:
    names = agent.neighbours
    xs, offsets, lookup = stacked_symbols(spec, names)
    own_off = offsets[names.index(agent.name)]
    own = slice(own_off, own_off + agent.model.n)
    where = f"agents[{agent.index}].task"
    terms = lower(agent)
    if tstar_override:
        # the parts of an until share one t* (docs/method.md §2): moving one F[t*,t*] psi2 term
        # moves every psi2 term and the end of G[0,t*] psi1 of that operator
        until: dict[int, float] = {}
        for i, t in enumerate(terms):
            if t.role is Role.UNTIL_RIGHT and tstar_override.get(i) is not None:
                until.setdefault(t.operator, tstar_override[i])
        terms = tuple(
            replace(t, deactivation=until[t.operator])
            if t.role is Role.UNTIL_LEFT and t.operator in until
            else _with_tstar(t, until.get(t.operator) if t.role is Role.UNTIL_RIGHT
                             else tstar_override.get(i), agent)
            for i, t in enumerate(terms))
    backend = CasadiBackend(agent.barrier.smoothing)
    exprs = tuple(predicate_expr(t.predicate, agent.barrier.predicate_form) for t in terms)
    hs = tuple(evaluate(e, backend, lookup) for e in exprs)
    h_fn = ca.Function("h", [xs], [ca.vertcat(*hs)])
    lo, hi = domain_box(spec, names)
    x0bar = np.concatenate([np.asarray(spec.agent(n).x0) for n in names])
    h0 = np.asarray(h_fn(x0bar), dtype=float).ravel()
    r = tuple(_sup(h, xs, lo, hi, where, f"h = {to_text(e)}")[0] for e, h in zip(exprs, hs))
    return PreparedAgent(names, xs, offsets, own, terms, exprs, hs, h_fn, lo, hi, x0bar, h0, r)


def _with_tstar(term: Term, tstar: float | None, agent: Agent) -> Term:
    if tstar is None or tstar == term.tstar:
        return term
    off = term.deactivation
    if term.kind is Kind.EVENTUALLY and (agent.barrier.deactivate_eventually == "tstar"
                                         or term.role is Role.UNTIL_RIGHT):
        off = tstar
    return Term(term.operator, term.role, term.predicate, term.kind, term.a, term.b, tstar, off)


def _common_tstar(a: float, b: float, *choices) -> float:
    """t* in [a, b] for two agents' ``(eventually_time, t*)``: a numeric choice that fits
    the intersection wins; otherwise the first named rule (default "mid") on [a, b]."""
    from .lowering import eventually_time
    for rule, tstar in choices:
        if not isinstance(rule, str) and a <= tstar <= b:
            return tstar
    rules = [rule for rule, _ in choices if isinstance(rule, str)]
    return eventually_time(a, b, rules[0] if rules else "mid")


def shared_eventually(spec: Spec) -> dict[str, dict[int, float]]:
    """Eventually terms that two agents share get one common t* (docs/method.md §7.2).

    Two terms are "the same" when their predicate functions agree on random states of the
    whole team (||p1 + g1 - p2|| and ||p2 - g1 - p1|| are).  The common t* is the
    ``eventually_time`` rule applied to the intersection of their intervals."""
    names = tuple(a.name for a in spec.agents)
    xs, _, lookup = stacked_symbols(spec, names)
    rng = np.random.default_rng(1)
    samples = rng.uniform(-5, 5, size=(8, int(xs.numel())))
    found: list[tuple[np.ndarray, Agent, int, Term]] = []
    for agent in spec.agents:
        for i, term in enumerate(lower(agent)):
            if term.kind is not Kind.EVENTUALLY:
                continue
            h = evaluate(predicate_function(term.predicate), CasadiBackend(), lookup)
            fn = ca.Function("h", [xs], [h])
            found.append((np.array([float(fn(s)) for s in samples]), agent, i, term))
    override: dict[str, dict[int, float]] = {}
    for u in range(len(found)):
        for v in range(u + 1, len(found)):
            (su, au, iu, tu), (sv, av, iv, tv) = found[u], found[v]
            if au is av or not np.allclose(su, sv, rtol=1e-12, atol=1e-12) or tu.tstar == tv.tstar:
                continue
            a, b = max(tu.a, tv.a), min(tu.b, tv.b)
            if a > b:
                continue  # disjoint intervals: no common t* exists; each keeps its own
            ts = _common_tstar(a, b, (au.barrier.eventually_time, tu.tstar),
                               (av.barrier.eventually_time, tv.tstar))
            override.setdefault(au.name, {})[iu] = ts
            override.setdefault(av.name, {})[iv] = ts
    return override
