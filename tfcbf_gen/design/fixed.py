"""The fixed rules (``[design] policy = "fixed"``): each term's gamma from the spec's
fractions of ``sup h_j`` (docs/method.md §1.4-§1.5), with no look at the team, the gains or
the sampled loop.  The design step (:mod:`tfcbf_gen.design.auto`) falls back on them where
it finds no joint room, and keeps them for a term whose gamma the spec fixes."""

from __future__ import annotations

import math

from ..errors import SpecError
from ..lang.printer import to_text
from ..synthesis.lowering import Term
from ..spec.types import Agent
from ..synthesis.prepare import PreparedAgent, r_des_of


def term_gamma(term: Term, r: float, h0: float, p: int, agent: Agent, where: str,
                      j: int = 0):
    """(gamma_0, gamma_inf, l) of one term: the rules of docs/method.md §1.4-§1.5."""
    opts, eta = agent.barrier, agent.tuning.eta
    r_des = r_des_of(opts, j)
    gi = opts.gamma_inf_fraction * r
    if gi <= r_des:
        raise SpecError(where, f"gamma_inf = {gi:.6g} for '{to_text(term.predicate)}' is not "
                               f"above the robustness target r_des = {r_des:g} "
                               f"(sup h = {r:.6g}); raise gamma_inf_fraction or lower r_des")
    if term.tstar <= 0:
        return gi, gi, 0.0  # must hold from t = 0: constant gamma
    if opts.init == "fixed_time":
        g0 = opts.gamma0_fraction * r
    else:
        g0 = min(h0 - math.log(p) / eta - opts.lindemann_margin, gi)
    if g0 >= gi:
        return gi, gi, 0.0
    if opts.gamma == "linear":
        return g0, gi, 0.0
    if g0 < r_des:
        l_min = math.log((gi - g0) / (gi - r_des)) / term.tstar
        return g0, gi, opts.decay_factor * l_min
    return g0, gi, 1.0 / term.tstar


def gammas(prep: PreparedAgent, agent: Agent) -> list[tuple[float, float, float]]:
    """(gamma_0, gamma_inf, l) of every term by the fixed rules of docs/method.md §1.4-§1.5."""
    where = f"agents[{agent.index}].task"
    return [term_gamma(term, r, float(h0), len(prep.terms), agent, where, j)
            for j, (term, r, h0) in enumerate(zip(prep.terms, prep.r, prep.h0))]
