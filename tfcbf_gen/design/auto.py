r"""The design step of ``build``: every free tuning value, chosen so that the theory's
conditions hold and the task is guaranteed whenever that is possible.

A value the spec gives is kept (and checked by ``bounds``); a value left out or written
``"auto"`` is designed here.  The rules, per agent ``k`` with terms ``j = 1..p``
(equation labels of the paper; ``h_j`` concave, ``b_j = h_j - gamma_j(t)``):

1. **Room** (:func:`tfcbf_gen.synthesis.team.joint_room`): at every deadline tau in {t*_j}, with the
   terms that must hold there, ``R(tau) = max_x min_j (h_j(x) - r_des_j)``; ``M = min R``,
   ``hhat_j`` = h_j at the maximisers.  ``M <= 0``: no tuning helps.
2. **Residual** ``eps`` (``[design].residual``, default ``M/4``); target ``c_j = eps + r_des_j``.
   After ``T_k`` the loop keeps ``H >= -level`` (Proposition 2, eq. (D3), with the exact
   level ``1.1 V*``) and ``b_j >= H`` (eq. (barrier)), so every deadline met after ``T_k`` has
   ``h_j(t*_j) >= gamma_j(t*_j) - level``.
3. **eta** = ``8 ln(p) / M``: the smooth-min gap ``ln(p)/eta`` of eq. (barrier) is ``M/8``
   (``p = 1``: ``H = b_1`` and eta has no effect).
4. **gamma_0** = ``h_j(xbar_0) - ln(p)/eta - M/16``, so that ``H(xbar_0, 0) >= M/16 > 0``: the
   loop starts inside C(0), ``V_k(0) = 0`` and the time to the residual level from x0 is 0
   (the uniform ``T_k`` of eq. (T) still bounds the recovery from any disturbance).
5. **gamma_inf** = ``c_j + min(hhat_j - c_j, c_j - gamma_0) / 2``: half the room above the
   target (every mode keeps an interior, the paper's Assumption 1), at most half the rise of
   gamma.  **No dependence on sup h over the domain**: a predicate x0 meets with margin, or
   one due at ``t* = 0``, gets the constant ``gamma = c_j`` and costs only ``c_j``.
6. **decay** ``l_j = 1.05 (1/t*) ln((gamma_inf - gamma_0) / (gamma_inf - c_j))``: the smallest
   decay with ``gamma_j(t*_j) >= c_j``, plus 5 %.  When that exponential gamma rises faster
   than the input box follows (rule 9) or leaves no interior, the linear family (the least
   peak rate, ``(gamma_inf - gamma_0)/t*``) is used for the agent.
7. **mu** = 4 (the paper's value), **alpha = beta = s**: the largest of ``s_eps``
   (``1.1 V*(s) <= 0.8 eps``, Lemma 1 eq. (fx) with ``a3 = delta``; 0.8 leaves a guaranteed
   margin of ``0.2 eps``), ``s_T`` (exact uniform ``T(s) <= 0.95 fixed_time``, default the
   earliest positive deadline; :func:`fixedtime_exact.design_gains`) and ``1.25 s_rho``, where
   ``s_rho = max_t (delta - dH/dt) / (H_max^{1+1/mu} + H_max^{1-1/mu})`` is the gain at which
   the rho condition with delta (the remark after Theorem 1, eq. (rho)) holds with zero
   margin at the top of the barrier (``H`` does not depend on alpha, beta: the tops are
   computed once).  ``s <= 1/(2 dt)``: one period's change of rho at ``|H| = 1``,
   ``dt rho'(1) = 2 s dt``, stays below 1; a capped gain is reported.
8. **delta** (eq. (CLF); Proposition 2 needs ``delta >= C~ ||dH/dxbar||``): the gains are
   designed for ``delta_d``, the analytic bound ``C~ max_j sup ||dh_j/dxbar||`` where it
   exists.  It bounds every trajectory's estimate (the softmax weights of eq. (barrier) are
   a convex combination), and V*, T and the rho margin are monotone in delta, so the
   trajectory fixed point the controller uses keeps every condition: the fixed point of the
   design is reached at once.  Without an analytic bound (``delta_method = "trajectory"``)
   the design iterates: ``delta_d = C~ ||dH/dxbar(xbar_0, 0)||``, gains, trajectory delta,
   gains again, until the trajectory delta no longer exceeds ``delta_d``.
9. **Input box** (an estimate at x0): ``max_{u in box} dh_j/dx_k (f + g u)`` must exceed the
   peak rise of ``gamma_j`` plus delta; below even the least rise ``(c_j - h_j(x0))/t*_j``
   plus delta, the deadline is too close for the input bounds (impossible, by that much).

Conditions no tuning can meet are reported with their amount (``impossible``).  With no
joint room (rule 1) the agent falls back to the fixed rules of :mod:`tfcbf_gen.design.fixed` (least
violation, as before); a deadline too close keeps the designed values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import casadi as ca
import numpy as np

from . import fixedtime_exact
from . import fixed
from ..synthesis.barrier import AgentBarrier, Design, build_agent
from ..synthesis.prepare import PreparedAgent, r_des_of
from ..errors import TfcbfError
from ..models.dynamics import dynamics_function
from ..spec.types import Agent, Spec
from ..synthesis.team import Conflict, conflicts, joint_room

#: ``(designed team) -> {agent: the delta measured along its closed loop}`` (rule 8)
TrajectoryDelta = Callable[[Design], "dict[str, float]"]

DEFAULT_MU = 4.0
RHO_MARGIN = 1.25  # alpha = beta >= 1.25 s_rho: the rho-with-delta margin is 25 % of rho
DELTA_ITERATIONS = 4
LEVEL_SHARE = 0.8  # gains for the level 0.8 eps: a guaranteed margin of 0.2 eps beyond r_des
T_SHARE = 0.95  # and for 0.95 T: the T reported for the controller's own (smaller) delta,
#                 to its own level 1.1 V*, is not monotone in delta


@dataclass(frozen=True)
class Choice:
    name: str  # "alpha", "gamma_inf[2]", ...
    value: float | str
    source: str  # "given" (the spec), "designed", "rule" (the fixed rules, design/fixed.py)
    reason: str


@dataclass(frozen=True)
class AgentDesign:
    name: str
    choices: tuple[Choice, ...]
    room: float  # M of rule 1
    residual: float  # eps
    fixed_time: float  # T target
    delta_design: float  # the delta the gains are designed for
    impossible: tuple[str, ...]  # conditions no tuning meets, with their amounts
    shortfalls: tuple[str, ...]  # what this design misses: input box (an estimate), interior
    tops: tuple  # (t, H_max, dH/dt) of analysis.barrier_tops, reused by bounds


@dataclass(frozen=True)
class DesignReport:
    agents: tuple[AgentDesign, ...]
    conflicts: tuple[Conflict, ...]

    def agent(self, name: str) -> AgentDesign:
        return next(a for a in self.agents if a.name == name)

    def conflicts_of(self, name: str) -> tuple[Conflict, ...]:
        return tuple(c for c in self.conflicts if name in c.agents)


# ---------------------------------------------------------------------------------- rules


def _term_gammas(agent: Agent, prep: PreparedAgent, eps: float, eta: float, M: float,
                 hhat: list[float], choices: list[Choice]) -> list[tuple[float, float, float]]:
    """Rules 4-6 for every term; a term whose gamma_0 and gamma_inf the spec fixes keeps
    the fixed rules of docs/method.md §1.4-§1.5 (:func:`tfcbf_gen.design.fixed.term_gamma`)."""
    opts = agent.barrier
    given = opts.given
    p = len(prep.terms)
    gap = math.log(p) / eta
    factor = opts.decay_factor if "decay_factor" in given else 1.05
    out = []
    for j, term in enumerate(prep.terms):
        c = eps + r_des_of(opts, j)
        fixed_g0 = "gamma0_fraction" in given or "init" in given
        if "gamma_inf_fraction" in given and fixed_g0:
            out.append(fixed.term_gamma(term, prep.r[j], float(prep.h0[j]), p, agent,
                                         f"agents[{agent.index}].task", j))
            choices.append(Choice(f"gamma[{j + 1}]", out[-1][1], "given",
                                  "gamma_0, gamma_inf from the spec's fractions of sup h"))
            continue
        if fixed_g0:
            g0 = (opts.gamma0_fraction * prep.r[j] if opts.init == "fixed_time"
                  else float(prep.h0[j]) - gap - opts.lindemann_margin)
        else:
            g0 = float(prep.h0[j]) - gap - M / 16
        if "gamma_inf_fraction" in given:
            gi = opts.gamma_inf_fraction * prep.r[j]
            why = "given fraction of sup h"
        elif term.tstar <= 0 or g0 >= c:
            gi = c
            why = ("due at t = 0: constant residual + r_des" if term.tstar <= 0 else
                   "x0 meets it with margin: constant residual + r_des (costs only that)")
        else:
            gi = c + max(min(hhat[j] - c, c - g0) / 2, 1e-9)
            why = "target + half the joint room above it (at most half of gamma's rise)"
        if term.tstar <= 0 or g0 >= gi:
            out.append((gi, gi, 0.0))
        elif opts.gamma == "linear":
            out.append((g0, gi, 0.0))
        elif gi > c:
            l_min = math.log((gi - g0) / (gi - c)) / term.tstar if g0 < c else 0.0
            out.append((g0, gi, max(factor * l_min, 1.0 / term.tstar)))
        else:
            out.append((g0, gi, 1.0 / term.tstar))  # gi <= target: reported by bounds
        g0, gi, l = out[-1]
        choices.append(Choice(f"gamma_inf[{j + 1}]", gi, "designed"
                              if "gamma_inf_fraction" not in given else "given", why))
        choices.append(Choice(f"gamma_0[{j + 1}]", g0, "designed" if not fixed_g0 else "given",
                              "h(x0) - ln(p)/eta - M/16: H(x0, 0) > 0" if not fixed_g0 else
                              f"init = {opts.init}"))
        choices.append(Choice(f"decay[{j + 1}]", l, "designed", f"{factor:g} x the smallest "
                              f"decay with gamma(t*) >= {c:.4g}" if l else "constant gamma"))
    return out


def _input_rate(agent: Agent, prep: PreparedAgent, ab: AgentBarrier, delta: float,
                eps: float) -> list[tuple[str, bool]]:
    """Terms whose gamma rises faster than the input box can raise h_j at x0 (an estimate
    at x0: ``max_{u in box} dh_j/dx_k (f + g u) >= max_t gamma_j'(t) + delta``), each with
    whether even the least rise ``(eps + r_des_j - h_j(x0)) / t*_j`` is out of reach."""
    if all(math.isinf(v) for v in agent.u_min + agent.u_max):
        return []
    dyn = dynamics_function(agent.model)
    f, g = (np.asarray(v, dtype=float) for v in dyn(prep.x0bar[prep.own]))
    grad = ca.Function("dh", [prep.xs], [ca.jacobian(ca.vertcat(*prep.hs), prep.xs)])
    J = np.asarray(grad(prep.x0bar), dtype=float)[:, prep.own]
    out = []
    for j, d in enumerate(ab.terms):
        if d.tstar <= 0 or d.gamma_0 >= d.gamma_inf:
            continue
        rise = (d.decay * (d.gamma_inf - d.gamma_0) if d.family == "exponential"
                else (d.gamma_inf - d.gamma_0) / d.tstar)
        a = J[j] @ g
        best = float(J[j] @ f.ravel() + np.sum(np.maximum(a * np.asarray(agent.u_min),
                                                           a * np.asarray(agent.u_max))))
        least = (eps + r_des_of(agent.barrier, j) - float(prep.h0[j])) / d.tstar
        if best < least + delta:
            out.append((f"deadline too close for the input box: '{d.term.text}' must rise "
                        f"by at least {least:.4g}/s until t* = {d.tstar:g}, plus delta = "
                        f"{delta:.4g}, but the input raises h by at most {best:.4g}/s at x0 "
                        f"(short by {least + delta - best:.4g})", True))
        elif best < rise + delta:
            out.append((f"'{d.term.text}': gamma rises at up to {rise:.4g}/s and the QP adds "
                        f"delta = {delta:.4g}, but the input box raises h by at most "
                        f"{best:.4g}/s at x0 (short by {rise + delta - best:.4g})", False))
    return out


def _rho_gain(tops, delta: float, mu: float) -> tuple[float, str]:
    """s_rho of rule 7 and where it binds; inf (with the reason) if some H_max <= 0."""
    worst, at = 0.0, ""
    for t, Hmax, dHdt in tops:
        if not (math.isfinite(Hmax) and Hmax > 0):
            return math.inf, f"H_max = {Hmax:.4g} <= 0 at t = {t:.4g}: no interior"
        s = (delta - dHdt) / (Hmax ** (1 + 1 / mu) + Hmax ** (1 - 1 / mu))
        if s > worst:
            worst, at = s, f"t = {t:.4g}"
    return worst, at


def _gains(agent: Agent, ad_tops, delta: float, eps: float, T_target: float, factor: float,
           dt: float, choices: list[Choice], shortfalls: list[str]
           ) -> tuple[float, float, float]:
    """Rule 7: (alpha, beta, mu)."""
    t, given = agent.tuning, agent.tuning.given
    mu = t.mu if "mu" in given else DEFAULT_MU
    choices.append(Choice("mu", mu, "given" if "mu" in given else "designed",
                          "the paper's mu (exponents 1 +- 1/mu)"))
    if {"alpha", "beta"} <= given:
        for k in ("alpha", "beta"):
            choices.append(Choice(k, getattr(t, k), "given", "from the spec"))
        return t.alpha, t.beta, mu
    s_rho, at = _rho_gain(ad_tops, delta, mu)
    if not math.isfinite(s_rho):
        shortfalls.append(f"the barrier has no interior: {at}")
    level = LEVEL_SHARE * eps
    v = level / factor
    s_eps = delta / (v ** (1 + 1 / mu) + v ** (1 - 1 / mu)) if delta > 0 else 0.0
    s_et = fixedtime_exact.design_gains(mu, delta, level, T_SHARE * T_target, factor)[0]
    cands = [(s_eps, f"level target_factor V* <= {LEVEL_SHARE:g} residual = {level:.4g}"),
             (s_et if s_et > s_eps * (1 + 1e-9) else 0.0,
              f"uniform fixed time T <= {T_target:.4g} s"),
             (RHO_MARGIN * s_rho if math.isfinite(s_rho) else 0.0,
              f"rho condition with delta at the top ({at}), 25 % margin")]
    s, why = max(cands, key=lambda c: c[0])
    cap = 1.0 / (2.0 * dt)
    if s > cap:
        shortfalls.append(f"alpha = beta = {s:.4g} ({why}) exceeds 1/(2 dt) = {cap:.4g}, the "
                          "most a sampled loop of this period follows (dt rho'(1) = 2 s dt "
                          "<= 1); capped there")
        s, why = cap, f"capped at 1/(2 dt) (wanted: {why})"
    for k in ("alpha", "beta"):
        if k in given:
            choices.append(Choice(k, getattr(t, k), "given", "from the spec"))
        else:
            choices.append(Choice(k, s, "designed", why))
    return (t.alpha if "alpha" in given else s), (t.beta if "beta" in given else s), mu


def _delta_design(spec: Spec, agent: Agent, ab: AgentBarrier) -> tuple[float, str]:
    from .analysis import delta_analytic, delta_sampled, round_up
    if agent.tuning.delta is not None:
        return agent.tuning.delta, "given"
    probe = Design(spec, (ab,))
    est = delta_analytic(probe, ab)
    if est.value is not None:
        return est.value, "analytic"
    if spec.analysis.delta_method != "trajectory":
        return delta_sampled(probe, ab).value, "sampled"
    # the trajectory iteration of rule 8 starts from the gradient at the initial state
    x0bar = np.concatenate([np.asarray(spec.agent(n).x0) for n in ab.neighbours])
    g = np.linalg.norm(ab.evaluate(x0bar, 0.0)[2])
    return round_up(agent.tuning.c_tilde * float(g)), "trajectory start (at x0)"


def design_agent(spec: Spec, agent: Agent, prep: PreparedAgent,
                 delta_floor: float = 0.0) -> tuple[AgentBarrier, AgentDesign]:
    """Rules 1-9 for one agent (see the module docstring).  When the exponential gamma
    rises faster than the input box allows and the spec does not fix the family, the
    linear family (the least peak rate, (c_j - gamma_0) / t*) is tried instead."""
    ab, ad = _design_agent(spec, agent, prep, delta_floor)
    if ad.shortfalls and "gamma" not in agent.barrier.given and not ad.impossible:
        lin = replace(agent, barrier=replace(agent.barrier, gamma="linear"))
        ab2, ad2 = _design_agent(spec, lin, prep, delta_floor)
        if len(ad2.shortfalls) < len(ad.shortfalls):
            why = "; ".join(ad.shortfalls)
            return ab2, replace(ad2, choices=(Choice("gamma family", "linear", "designed",
                                                     f"linear (least peak rate): the "
                                                     f"exponential one misses: {why}"),)
                                + ad2.choices)
    return ab, ad


def _eta(agent: Agent, p: int, M: float, fallback: bool, choices: list[Choice]) -> float:
    """Rule 3."""
    if "eta" in agent.tuning.given:
        choices.append(Choice("eta", agent.tuning.eta, "given", "from the spec"))
        return agent.tuning.eta
    if fallback or p == 1:
        choices.append(Choice("eta", agent.tuning.eta, "rule", "one term: H = b_1, eta has "
                              "no effect" if p == 1 else "fallback: the previous default"))
        return agent.tuning.eta
    eta = min(max(8 * math.log(p) / M, 1.0), 100.0)
    choices.append(Choice("eta", eta, "designed", f"smooth-min gap ln({p})/eta = M/8"))
    return eta


def _design_agent(spec: Spec, agent: Agent, prep: PreparedAgent,
                  delta_floor: float) -> tuple[AgentBarrier, AgentDesign]:
    from .analysis import barrier_tops
    p = len(prep.terms)
    r_des = [r_des_of(agent.barrier, j) for j in range(p)]
    choices: list[Choice] = []
    impossible: list[str] = []
    M, hhat, where = joint_room(spec, prep, r_des)
    eps = spec.design.residual if spec.design.residual is not None else M / 4
    if M <= 0:
        impossible.append(f"no joint room: the predicates miss their desired robustness "
                          f"together by {-M:.4g} ({where})")
    elif eps >= M:
        impossible.append(f"the residual target {eps:.4g} is not below the joint room "
                          f"{M:.4g} of the predicates ({where})")
    choices.append(Choice("residual", eps, "given" if spec.design.residual else "designed",
                          "[design].residual" if spec.design.residual else
                          f"a quarter of the joint room M = {M:.4g} ({where})"))
    eta = _eta(agent, p, M, bool(impossible), choices)
    agent = replace(agent, tuning=replace(agent.tuning, eta=eta))
    if impossible:  # least violation: the fixed rules, as before the design step
        gammas = fixed.gammas(prep, agent)
    else:
        gammas = _term_gammas(agent, prep, eps, eta, M, hhat, choices)
    ab = build_agent(spec, agent, prep=prep, gammas=gammas)
    positive = [d.tstar for d in ab.terms if d.tstar > 0]
    T_target = spec.design.fixed_time or (min(positive) if positive else spec.horizon)
    choices.append(Choice("fixed_time", T_target, "given" if spec.design.fixed_time else
                          "designed", "[design].fixed_time" if spec.design.fixed_time else
                          "the earliest positive deadline t*"))
    delta, how = _delta_design(spec, agent, ab)
    delta = max(delta, delta_floor)
    tops = tuple(barrier_tops(Design(spec, (ab,)), ab))
    shortfalls: list[str] = []
    if impossible:
        t = agent.tuning
        alpha, beta, mu = t.alpha, t.beta, t.mu
    else:
        alpha, beta, mu = _gains(agent, tops, delta, eps, T_target,
                                 spec.analysis.target_factor, spec.dt, choices, shortfalls)
    choices.append(Choice("delta_design", delta, "designed" if how != "given" else "given",
                          f"{how} bound C~ sup |dH/dxbar| the gains are designed for"))
    agent = replace(agent, tuning=replace(agent.tuning, alpha=alpha, beta=beta, mu=mu))
    ab = replace(ab, agent=agent)
    for msg, least in _input_rate(agent, prep, ab, delta, eps):
        (impossible if least else shortfalls).append(msg)
    return ab, AgentDesign(agent.name, tuple(choices), M, eps, T_target, delta,
                           tuple(impossible), tuple(shortfalls), tops)


def design(spec: Spec, preps: dict[str, PreparedAgent],
           trajectory_delta: TrajectoryDelta | None = None) -> Design:
    """The ``"auto"`` policy: check the team, design every agent, and iterate delta where no
    analytic bound exists (rule 8).  ``trajectory_delta`` measures the designed loop's delta
    (the closed loop runs in :mod:`tfcbf_gen.control`, a later stage, so the caller passes
    it in: :func:`tfcbf_gen.design.pipeline.build`); without it the iteration is skipped and
    said so in the agent's shortfalls."""
    team = conflicts(spec, preps)
    pairs = [design_agent(spec, a, preps[a.name]) for a in spec.agents]
    result = _assemble(spec, pairs, team)
    iterate = [a.name for a, (_, r) in zip(spec.agents, pairs)
               if a.tuning.delta is None and spec.analysis.delta_method == "trajectory"
               and any(c.name == "delta_design" and "trajectory" in c.reason
                       for c in r.choices)]
    if iterate and trajectory_delta is None:
        note = ("the trajectory delta of the designed loop was not measured (no closed loop "
                "was given to the design step); the gains are designed for the start value")
        return _assemble(spec, _noted(pairs, iterate, note), team)
    for _ in range(DELTA_ITERATIONS if iterate else 0):
        try:
            est = trajectory_delta(result)
        except (TfcbfError, ArithmeticError) as exc:  # a loop that leaves double precision
            note = f"the trajectory delta of the designed loop could not be computed ({exc})"
            return _assemble(spec, _noted(pairs, iterate, note), team)
        raise_ = {n: est[n] for n in iterate if est[n] > result.report.agent(n).delta_design}
        if not raise_:
            break
        pairs = [design_agent(spec, a, preps[a.name], raise_.get(a.name, 0.0))
                 if a.name in raise_ else pair for a, pair in zip(spec.agents, pairs)]
        result = _assemble(spec, pairs, team)
    else:
        if iterate:  # the last redesign was not checked against its own trajectory
            note = (f"the delta iteration did not settle in {DELTA_ITERATIONS} rounds; the "
                    "gains may be designed for a delta below the trajectory's")
            result = _assemble(spec, _noted(pairs, iterate, note), team)
    return result


def _noted(pairs, names: list[str], note: str):
    """``pairs`` with ``note`` added to the shortfalls of the agents ``names``."""
    return [(ab, replace(r, shortfalls=r.shortfalls + (note,))) if r.name in names else (ab, r)
            for ab, r in pairs]


def _assemble(spec: Spec, pairs, team) -> Design:
    return Design(spec, tuple(ab for ab, _ in pairs),
                  DesignReport(tuple(r for _, r in pairs), team))
