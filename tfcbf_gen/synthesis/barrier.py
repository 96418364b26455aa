r"""Barrier synthesis: each agent's task becomes a TFCBF ``H^k(xbar_k, t)`` (Steps A, B, C).

Step A (docs/method.md §1; Lindemann & Dimarogonas, Steps A-C).  Every term ``j`` of the lowered
task (:mod:`tfcbf_gen.synthesis.lowering`) gets the barrier

    b_j(xbar, t) = h_j(xbar) - gamma_j(t),

with ``h_j`` the (concave) predicate function and ``gamma_j`` increasing to ``gamma_inf^j``:

    exponential:  gamma(t) = (gamma_0 - gamma_inf) e^{-l t} + gamma_inf
    linear:       gamma(t) = gamma_inf + (gamma_0 - gamma_inf) max(0, 1 - t / t*)

Parameters, docs/method.md §1.4-§1.5 (``r_j = sup_xbar h_j`` over the analysis domain):

    gamma_inf = gamma_inf_fraction * r_j                    (< r_j: C(t) stays non-empty)
    gamma_0   = gamma0_fraction * r_j                       (init = "fixed_time": no x0)
              = min(h_j(xbar0) - ln(p)/eta - margin, gamma_inf)   (init = "lindemann")
    l         = decay_factor * (1/t*) ln((gamma_inf - gamma_0) / (gamma_inf - r_des))
                if gamma_0 < r_des   (the smallest decay with gamma(t*) >= r_des), else 1/t*.

A term whose deadline is ``t* = 0`` (``G[0,b]``, the left part of an until) gets the constant
``gamma = gamma_inf``: it can be met from x0 only if x0 already satisfies it.

Step B (the paper's eq. (barrier); docs/method.md §3.1): the smooth minimum over the active terms,
evaluated in the shifted, overflow-free form with the *active mask* ``mask_j in {0, 1}``:

    bt_j = b_j if mask_j = 1, else BIG,      m = min_j bt_j,
    H    = m - (1/eta) ln sum_j exp(-eta (bt_j - m))
         = -(1/eta) ln sum_{j active} exp(-eta b_j),

so ``min_j b_j - ln(p)/eta <= H <= min_j b_j`` over the active terms (while they are below
``BIG = 1e20``; a discharged term never enters, whatever its ``h``).

Step C (the paper's switching rule, Section II-C): term ``j`` is active on ``[0, s_j]``
(``s_j = b_j`` of its interval, or ``t*`` for eventually with ``deactivate_eventually =
"tstar"``).  The mask is a runtime input computed from ``t`` and the sorted switching table,
so one CasADi function serves every mode; removing a term can only raise ``H``.

The generated function of agent ``k`` is ``(xbar_k, t, mask) -> (H, dH/dx_k, dH/dxbar_k,
dH/dt)``, where ``dH/dt`` is the partial derivative (``-sum_j w_j gamma_j'(t)``, ``w`` the
softmax weights).  A second function ``(xbar_k, t, mask) -> |d^2H/dx_k^2|_F`` (the
Frobenius norm of the own-state Hessian) serves the sampled-data row of the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..errors import SpecError
from ..lang.expr import CasadiBackend, evaluate
from .lowering import Kind, Role, Term, lower, switching_instants
from .optim import maximise
from ..lang.printer import to_text
from ..spec.load import Agent, BarrierOptions, Spec
from ..spec.tasks import predicate_function
from ..lang.syntax import AgentRef, BinOp, Call, Name, Num, Predicate, children

BIG = 1e20  # the value of a masked term in the smooth minimum
SUP_H_LIMIT = 1e9  # largest sup h_j accepted (spec.RANGES are chosen against it)


@dataclass(frozen=True)
class TermDesign:
    """One Step-A term with its chosen gamma parameters (all inspectable)."""

    term: Term
    h_text: str  # the predicate function h_j as built (after predicate_form)
    r: float  # sup h_j over the domain
    gamma_0: float
    gamma_inf: float
    decay: float  # l (exponential); 0 for linear
    family: str

    @property
    def tstar(self) -> float:
        return self.term.tstar

    def gamma(self, t):
        """gamma_j(t) for a float or CasADi symbol."""
        g0, gi, ts = self.gamma_0, self.gamma_inf, self.term.tstar
        if g0 == gi:
            return gi + 0 * t
        if self.family == "exponential":
            return (g0 - gi) * _exp(-self.decay * t) + gi
        return gi + (g0 - gi) * _fmax(0.0, 1.0 - t / ts)


def _exp(x):
    return ca.exp(x) if isinstance(x, (ca.SX, ca.MX)) else math.exp(x)


def _fmax(a, b):
    return ca.fmax(a, b) if isinstance(b, (ca.SX, ca.MX)) else max(a, b)


@dataclass(frozen=True)
class AgentBarrier:
    """The TFCBF of one agent: its terms, switching table and CasADi functions."""

    agent: Agent
    neighbours: tuple[str, ...]
    offsets: tuple[int, ...]  # start of each neighbour's block in xbar
    own: slice  # the agent's own block in xbar
    nbar: int
    eta: float
    terms: tuple[TermDesign, ...]
    switching: tuple[float, ...]
    function: ca.Function  # (xbar, t, mask) -> (H, dHdx_k, dHdxbar, dHdt)
    h_function: ca.Function  # xbar -> (h_1 .. h_p)
    warnings: tuple[str, ...]
    # (xbar, t, mask) -> (H, dHdx_k, dHdt, L): L = |d2H/dx_k2|_F is the local curvature of H
    # in the own states, which the sampled-data row of :mod:`tfcbf_gen.control.controller` takes for
    # the Lipschitz constant of dH/dx_k over one period; the generated C of a sampled agent
    # evaluates H and its derivatives with it (one pass)
    curvature: ca.Function | None = None
    dt: float = math.nan  # the spec's controller period

    @property
    def p(self) -> int:
        """The number of terms, the paper's ``p_k``.  (The QP's slack weight is
        ``Tuning.slack_weight``; it is called ``p`` only inside :mod:`tfcbf_gen.control.qp` and the C
        solver, as in the QP's own formula.)"""
        return len(self.terms)

    def mask(self, t: float) -> np.ndarray:
        """Step C: 1 for the terms active at ``t`` (t <= s_j), else 0."""
        return np.array([1.0 if t <= d.term.deactivation else 0.0 for d in self.terms])

    def xbar(self, states: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([states[n] for n in self.neighbours])

    def evaluate(self, xbar, t: float):
        """``(H, dH/dx_k, dH/dxbar, dH/dt)`` as numpy values."""
        H, dk, dbar, dt = self.function(xbar, t, self.mask(t))
        return (float(H), np.asarray(dk, dtype=float).ravel(),
                np.asarray(dbar, dtype=float).ravel(), float(dt))


@dataclass(frozen=True)
class Design:
    spec: Spec
    agents: tuple[AgentBarrier, ...]
    report: object = None  # design.DesignReport: the chosen values, their reasons, conflicts

    def agent(self, name: str) -> AgentBarrier:
        return next(b for b in self.agents if b.agent.name == name)

    @property
    def warnings(self) -> tuple[str, ...]:
        return tuple(w for b in self.agents for w in b.warnings)


# ------------------------------------------------------------------------------- building


def stacked_symbols(spec: Spec, names: tuple[str, ...]):
    """A stacked SX state for ``names`` and a lookup for agent references into it."""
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
        idx = model.output_indices(node.output)
        return xs[start + idx[0]] if len(idx) == 1 else ca.vertcat(*[xs[start + i] for i in idx])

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


def build_agent(spec: Spec, agent: Agent, prep: PreparedAgent,
                gammas: list[tuple[float, float, float]]) -> AgentBarrier:
    """Steps B-C of one agent: its prepared terms with the chosen ``(gamma_0, gamma_inf, l)``
    of every term (:mod:`tfcbf_gen.design.auto` chooses them) become ``H`` and its derivatives."""
    terms, hs, xs, own = prep.terms, prep.hs, prep.xs, prep.own
    p = len(terms)
    designs, warnings = [], []
    for j, (term, e) in enumerate(zip(terms, prep.exprs)):
        g0, gi, l = gammas[j]
        designs.append(TermDesign(term, to_text(e), prep.r[j], g0, gi, l, agent.barrier.gamma))
        if term.tstar <= 0 and prep.h0[j] < gi:
            warnings.append(f"{agent.name}: '{term.text}' must hold from t = 0 but x0 violates "
                            f"its margin (h(x0) = {prep.h0[j]:.4g} < gamma_inf = {gi:.4g}); "
                            "only least violation is guaranteed for it (docs/method.md §1.5)")
        if term.role.is_until:
            warnings.append(f"{agent.name}: the until of operator {term.operator + 1} is "
                            "encoded as G[0,t*] psi1 & F[t*,t*] psi2 (sufficient, not necessary)")
    t, mask = ca.SX.sym("t"), ca.SX.sym("mask", p)
    # a masked term is the constant BIG (0 * b + BIG), not b + BIG: no finite h, however
    # large, overrides the mask; an active one is b + 0 * BIG = b, as before (arithmetic,
    # not if_else: the C stays float-clean, no real-to-bool conversion)
    bt = [mask[j] * (h - d.gamma(t)) + (1 - mask[j]) * BIG
          for j, (h, d) in enumerate(zip(hs, designs))]
    btv = ca.vertcat(*bt)
    m = ca.mmin(btv)
    eta = agent.tuning.eta
    H = m - ca.log(ca.sum1(ca.exp(-eta * (btv - m)))) / eta
    grad = ca.gradient(H, xs)
    dHdt = ca.jacobian(H, t)
    fn = ca.Function(f"{spec.name}_{agent.name}_barrier", [xs, t, mask],
                     [ca.densify(v) for v in (H, grad[own], grad, dHdt)],
                     ["xbar", "t", "mask"], ["H", "dH_dx", "dH_dxbar", "dH_dt"])
    # The sampled row's curvature L = |d2H/dx_k2|_F, in one function with the outputs of `fn`
    # that the step needs: the Hessian reuses the nodes of H and of its gradient (the same
    # operations, hence the same values to the bit as `fn`), so the generated C runs the
    # forward pass and the gradient once.
    hess = ca.jacobian(grad[own], xs)[:, own]
    curv_fn = ca.Function(f"{spec.name}_{agent.name}_curv", [xs, t, mask],
                          [ca.densify(v) for v in (H, grad[own], dHdt,
                                                   ca.sqrt(ca.sumsqr(hess)))],
                          ["xbar", "t", "mask"], ["H", "dH_dx", "dH_dt", "L"])
    switching = switching_instants(terms)
    return AgentBarrier(agent, prep.names, prep.offsets, own, int(xs.numel()), eta,
                        tuple(designs), switching, fn, prep.h_function,
                        tuple(dict.fromkeys(warnings)), curv_fn, spec.dt)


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
