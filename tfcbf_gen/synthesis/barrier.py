r"""Barrier synthesis: each agent's task becomes a TFCBF ``H^k(xbar_k, t)`` (Steps A, B, C).

Step A (docs/method.md §1; Lindemann & Dimarogonas, Steps A-C).  Every term ``j`` of the lowered
task (:mod:`tfcbf_gen.synthesis.lowering`), prepared by :mod:`tfcbf_gen.synthesis.prepare`
(``h_j`` over the stacked state ``xbar_k``, ``h_j(xbar_0)``, ``r_j``, ``t*``), gets the barrier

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
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .lowering import Term, switching_instants
from .prepare import PreparedAgent
from ..lang.printer import to_text
from ..spec.types import Agent, Spec

BIG = 1e20  # the value of a masked term in the smooth minimum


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
