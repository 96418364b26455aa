r"""What the theory promises for a spec: delta_k, eps_max, T_k, and the checks behind them.

``delta_k`` must bound the neighbours' unknown effect (the paper's Theorem 1 and
Proposition 1): ``delta_k >= C~_k sup ||dH^k/dxbar_k||``.  Four estimates (docs/method.md §3.3):

* ``fixed``: the spec's number.
* ``analytic``: ``||dH/dxbar|| <= max_j ||dh_j/dxbar||`` (the softmax weights are a convex
  combination); for ``h = c - ||A xbar + b||`` this is ``sigma_max(A)``, for affine ``h``
  the norm of its constant gradient.  A true bound; other predicates have none here.
* ``sampled``: the largest ``||dH/dxbar||`` over Latin-hypercube samples of the domain box
  and of ``[0, s_last]``.  An estimate from below of the sup.
* ``trajectory``: simulate, take ``C~ max_t ||dH/dxbar||`` along the closed loop, simulate
  again with it, until it repeats (what the paper's numbers suggest it did).

Every estimate is rounded *up* to four significant digits: conservative, and stable in the
last bits across platforms, so generated code is reproducible.

Checks: the rho condition (the paper's remark after Theorem 1 and docs/method.md §4), and joint
non-emptiness of every mode (docs/method.md §1.4 rule 5).  The fixed-time numbers come from
:mod:`tfcbf_gen.design.fixedtime_paper` and
:mod:`tfcbf_gen.design.fixedtime_exact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import fixedtime_exact, fixedtime_paper
from ..synthesis.barrier import AgentBarrier, Design
from ..synthesis.prepare import domain_box, stacked_symbols
from .fixedtime_paper import rho
from ..synthesis.optim import Maximiser, maximise
from ..errors import TfcbfError
from ..io.progress import Progress
from ..lang.expr import CasadiBackend, evaluate
from ..lang.printer import to_text
from ..spec.tasks import predicate_function
from ..lang.syntax import Call

def round_up(x: float, digits: int = 4) -> float:
    """The smallest number with ``digits`` significant digits that is ``>= x``."""
    if x <= 0 or not math.isfinite(x):
        return x
    r = float(f"{x:.{digits}g}")
    if r < x:
        e = math.floor(math.log10(x)) - (digits - 1)
        r = float(f"{r + 10.0 ** e:.{digits}g}")
    return r


@dataclass(frozen=True)
class DeltaEstimate:
    method: str
    value: float | None  # None: not available for this spec
    note: str = ""


@dataclass(frozen=True)
class Check:
    passed: bool
    margin: float
    where: str


def _grad_columns(ab: AgentBarrier, gradient: str) -> np.ndarray:
    cols = np.arange(ab.nbar)
    if gradient == "neighbours":
        cols = np.setdiff1d(cols, np.arange(ab.own.start, ab.own.stop))
    return cols


def delta_analytic(design: Design, ab: AgentBarrier) -> DeltaEstimate:
    spec, agent = design.spec, ab.agent
    xs, _, lookup = stacked_symbols(spec, ab.neighbours)
    xs_phys, _, phys_lookup = stacked_symbols(spec, ab.neighbours, physical=True)
    cols = _grad_columns(ab, spec.analysis.delta_gradient)
    worst = 0.0
    for d in ab.terms:
        pred = d.term.predicate
        h = evaluate(predicate_function(pred), CasadiBackend(), lookup)
        grad = ca.gradient(h, xs)
        if not ca.depends_on(grad, xs):  # affine predicate: constant gradient
            g = np.asarray(ca.evalf(grad), dtype=float).ravel()[cols]
            worst = max(worst, float(np.linalg.norm(g)))
            continue
        lhs = pred.lhs if pred.op == "<=" else pred.rhs
        if (agent.barrier.predicate_form == "norm" and isinstance(lhs, Call)
                and lhs.func == "norm"):
            e = evaluate(lhs.args[0], CasadiBackend(), lookup)
            J = ca.jacobian(e, xs)
            if not ca.depends_on(J, xs):
                A = np.asarray(ca.evalf(J), dtype=float)[:, cols]
                worst = max(worst, float(np.linalg.norm(A, 2)))
                continue
            bound = _lookahead_norm_bound(spec, ab, lhs.args[0], phys_lookup, xs_phys, cols)
            if bound is not None:
                worst = max(worst, bound)
                continue
        return DeltaEstimate("analytic", None, f"no a-priori gradient bound for "
                                               f"'{to_text(pred)}'")
    return DeltaEstimate("analytic", round_up(agent.tuning.c_tilde * worst),
                         "C~ max_j sup |dh_j/dxbar| (a bound)")


def _lookahead_norm_bound(spec, ab: AgentBarrier, e_node, phys_lookup, xs_phys,
                          cols: np.ndarray) -> float | None:
    """``sup |d norm(e)/dxbar|`` over ``cols`` for ``e`` affine in the positions, read at
    the control points of look-ahead agents (docs/method.md §8): ``e = C q(xbar)``, so the
    Jacobian is ``C`` times the block-diagonal ``dq_a/dx_a``, whose blocks have norm at most
    ``Model.control_gain`` (``sqrt(1 + l^2)``, ``sqrt(1 + tau^2)``, 1 for ``q = p``).
    Hence ``|J[:, cols]| <= |C[:, positions of the agents with a column in cols]|`` times
    the largest gain among those agents that ``e`` mentions.  None if ``e`` is not affine in the positions."""
    e = evaluate(e_node, CasadiBackend(), phys_lookup)
    J = ca.jacobian(e, xs_phys)
    if ca.depends_on(J, xs_phys):
        return None
    C = np.asarray(ca.evalf(J), dtype=float)
    keep, gain, off = [], 0.0, 0
    chosen = set(int(c) for c in cols)
    for name in ab.neighbours:
        model = spec.agent(name).model
        block = [off + i for i in model.output_indices("p")] if "p" in dict(model.outputs) \
            else []
        if chosen & set(range(off, off + model.n)) and np.any(C[:, block]):
            keep += block
            gain = max(gain, model.control_gain)
        off += model.n
    if not keep:
        return 0.0
    return float(np.linalg.norm(C[:, keep], 2)) * gain


def delta_sampled(design: Design, ab: AgentBarrier) -> DeltaEstimate:
    spec = design.spec
    an = spec.analysis
    rng = np.random.default_rng(an.seed)
    lo, hi = domain_box(spec, ab.neighbours)
    lo = np.where(np.isfinite(lo), lo, -math.pi)
    hi = np.where(np.isfinite(hi), hi, math.pi)
    n = an.samples
    # Latin hypercube: one sample per stratum in every coordinate.
    u = (rng.permuted(np.tile(np.arange(n), (ab.nbar + 1, 1)), axis=1).T
         + rng.uniform(size=(n, ab.nbar + 1))) / n
    X = lo + u[:, :-1] * (hi - lo)
    T = u[:, -1] * max(ab.switching[-1], spec.dt)
    masks = np.stack([ab.mask(t) for t in T])
    fn = ab.function.map(n)
    _, _, dbar, _ = fn(X.T, T[None, :], masks.T)
    G = np.asarray(dbar, dtype=float)[_grad_columns(ab, an.delta_gradient), :]
    worst = float(np.max(np.linalg.norm(G, axis=0)))
    return DeltaEstimate("sampled", round_up(ab.agent.tuning.c_tilde * worst),
                         f"max over {n} Latin-hypercube samples (an estimate from below)")


# -------------------------------------------------------------------------------- checks


def barrier_tops(design: Design, ab: AgentBarrier) -> list[tuple[float, float, float]]:
    """``(t, H_max(t), dH/dt at the maximiser)`` on a grid of [0, s_last] (midpoints, away
    from the switching instants); H_max(t) = max_xbar H over the domain box (concave)."""
    spec = design.spec
    rep = getattr(design, "report", None)
    if rep is not None and any(a.name == ab.agent.name for a in rep.agents):
        return list(rep.agent(ab.agent.name).tops)  # computed by the design step
    lo, hi = domain_box(spec, ab.neighbours)
    xs = ca.SX.sym("x", ab.nbar)
    t_sym, mask_sym = ca.SX.sym("t"), ca.SX.sym("mask", ab.p)
    H_sym = ab.function(xs, t_sym, mask_sym)[0]
    n = spec.analysis.rho_grid
    x = np.zeros(ab.nbar)
    tops = []
    solve = Maximiser(H_sym, xs, ca.vertcat(t_sym, mask_sym))
    bar = Progress(n, f"{ab.agent.name}: max H over the domain")
    for i, t in enumerate((np.arange(n) + 0.5) * ab.switching[-1] / n):
        bar.update(i)
        _, x, ok = solve(lo, hi, x, np.concatenate([[t], ab.mask(float(t))]))
        Hmax, _, _, dHdt = ab.evaluate(x, float(t)) if ok else (math.nan,) * 4
        tops.append((float(t), Hmax, dHdt))
    bar.close()
    return tops


def rho_condition(design: Design, ab: AgentBarrier, delta: float = 0.0,
                  tops: list[tuple[float, float, float]] | None = None) -> Check:
    """docs/method.md §4: at the top of the barrier, ``dH/dt + rho(H_max(t)) - delta >= chi > 0``.

    Where dH/dxbar = 0 the QP cannot move H up; the barrier must then not shrink faster than
    rho allows.  ``delta = 0`` is the paper's condition (its remark after Theorem 1).  With
    the controller's ``delta`` it asks more: that the QP constraint, which demands
    ``dH/dt + dH/dx_k (f + g u) >= delta - rho(H)``, can hold at the top without slack.
    Where it cannot, the exact QP answers near the top with ``u ~ c a / |a|^2`` and a sampled
    loop tends to oscillate (observed on the paper example with alpha = beta = 0.4)."""
    a = ab.agent
    g1, g2 = 1 + 1 / a.tuning.mu, 1 - 1 / a.tuning.mu
    worst, at = math.inf, ""
    for t, Hmax, dHdt in tops if tops is not None else barrier_tops(design, ab):
        if not math.isfinite(Hmax):
            return Check(False, math.nan, f"max H could not be computed at t = {t:.4g}")
        chi = rho(Hmax, a.tuning.alpha, a.tuning.beta, g1, g2) + dHdt - delta
        if chi < worst:
            worst, at = chi, f"t = {t:.4g}"
    return Check(worst > 0, worst, at)


def nonempty(design: Design, ab: AgentBarrier) -> Check:
    """The paper's Assumption 1: ``int C_k(t) = {xbar : H(xbar, t) > 0}`` is non-empty for
    all ``t``.  Two certificates per mode (docs/method.md §1.4 rule 5):

    * the limit ``gamma_j -> gamma_inf^j``: some xbar has
      ``-(1/eta) ln sum_{j active} exp(-eta (h_j(xbar) - gamma_inf^j)) > 0`` (which
      ``min_j (h_j - gamma_inf^j) > ln(p)/eta`` implies); since ``gamma_j <= gamma_inf^j`` it
      covers every t of the mode;
    * where that fails: ``max_xbar H(xbar, t) > 0`` at the end ``s^-`` of the mode.  Every
      gamma_j is non-decreasing, so ``H(xbar, t)`` is non-increasing in t within a mode and
      the value at ``s^-`` is the least over the mode: an exact check of the assumption
      (needed for sequences, e.g. two eventually-terms active together whose discs are far
      apart, which no single xbar meets at gamma_inf).

    The margin of a mode is the first certificate's value when it is positive, else the
    second's; the check's margin is the least over the modes."""
    spec = design.spec
    lo, hi = domain_box(spec, ab.neighbours)
    xs = ca.SX.sym("x", ab.nbar)
    h = ab.h_function(xs)
    worst, where = math.inf, ""
    starts = [0.0] + [sw + spec.dt / 2 for sw in ab.switching[:-1]]
    for t, end in zip(starts, ab.switching):
        act = [j for j, on in enumerate(ab.mask(t)) if on]
        b = ca.vertcat(*[h[j] - ab.terms[j].gamma_inf for j in act])
        m = ca.mmin(b)
        smooth_min = m - ca.log(ca.sum1(ca.exp(-ab.eta * (b - m)))) / ab.eta
        value, _, ok = maximise(smooth_min, xs, lo, hi, np.zeros(ab.nbar))
        if not ok:
            return Check(False, math.nan, f"the solver failed for the mode starting at "
                                          f"t = {t:.4g}")
        what = f"mode starting at t = {t:.4g}"
        if value <= 0:
            te = end - min(spec.dt / 2, 1e-6 * max(1.0, end))
            H = ab.function(xs, te, ab.mask(t))[0]
            exact, _, ok2 = maximise(H, xs, lo, hi, np.zeros(ab.nbar))
            if ok2 and exact > 0:
                value, what = exact, f"mode starting at t = {t:.4g}, max H at its end"
        if value < worst:
            worst, where = value, what
    return Check(worst > 0, worst, where)


# -------------------------------------------------------------------------------- bounds


def fixed_time_bounds(design: Design, ab: AgentBarrier, delta: float) -> dict:
    t = ab.agent.tuning
    an = design.spec.analysis
    try:
        paper = fixedtime_paper.paper_bounds(t.alpha, t.beta, t.mu, delta, an.k)
        exact = fixedtime_exact.exact_bounds(t.alpha, t.beta, t.mu, delta, an.target_factor)
    except (OverflowError, ValueError) as exc:
        raise TfcbfError(f"agent {ab.agent.name}: the fixed-time bounds for alpha = {t.alpha:g}, "
                         f"beta = {t.beta:g}, mu = {t.mu:g}, delta = {delta:g} cannot be "
                         f"computed in double precision ({exc})") from None
    out = {"paper": {"branch": paper.branch, "eps_max": paper.eps_max, "T": paper.T},
           "exact": {"V_star": exact.V_star, "target": exact.target, "T": exact.T}}
    # the comparison from the actual start V_k(0) = max(0, -H(xbar_0, 0)) (Lemma 1, eq. (int))
    x0bar = np.concatenate([np.asarray(design.spec.agent(n).x0) for n in ab.neighbours])
    V0 = max(0.0, -ab.evaluate(x0bar, 0.0)[0])
    T0 = fixedtime_exact.time_to_reach(t.alpha, t.beta, t.mu, delta, V0, exact.target)
    out["guarantee"] = guarantee(ab, exact.T, exact.target, min(T0, exact.T))
    if paper.branch == fixedtime_paper.BRANCH_ABOVE:
        corr = fixedtime_paper.corrected_first_branch(t.alpha, t.beta, t.mu, delta, an.k)
        out["paper_corrected"] = {"T": corr.T, "eps_max": corr.D_bound, "k": an.k,
                                  "note": "eq. (T) first branch corrected (docs/method.md §5.2)"}
    return out


def guarantee(ab: AgentBarrier, T: float, level: float, T_x0: float | None = None) -> dict:
    """What the fixed-time result implies for the task (docs/method.md §1.5).

    After ``T`` the closed loop keeps ``H >= -level``; since ``b_j >= H`` that gives
    ``h_j(t*_j) >= gamma_j(t*_j) - level`` at each deadline reached after ``T``: a lower bound
    on the predicate's robustness.  ``T`` is uniform in x0 (eq. (T)); ``T_x0`` is the
    comparison time from the actual ``V_k(0)`` (0 when x0 starts inside the level set, which
    is forward invariant), and it is the one the deadlines are compared with.
    Satisfaction is guaranteed when every deadline comes after ``T_x0`` and every such
    bound is >= 0; otherwise only least violation is."""
    margins = []
    before_T = []  # deadlines the fixed-time bound (from x0) does not reach in time
    T_x0 = T if T_x0 is None else T_x0
    for d in ab.terms:
        if d.tstar < T_x0:
            before_T.append(d.term.text)
        margins.append(d.gamma(d.tstar) - level)
    worst = min(margins)
    return {"first_deadline": min(d.tstar for d in ab.terms), "T": T, "T_from_x0": T_x0,
            "deadlines_before_T": before_T, "worst_margin": worst,
            "satisfaction_guaranteed": not before_T and worst >= 0}
