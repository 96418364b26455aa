"""Lowering a task into barrier *terms*: one term per predicate and temporal obligation.

Each operator of ``phi_k`` becomes Step-A terms ``b_j = h_j - gamma_j(t)`` (docs/method.md §1):

* ``G[a,b] psi``: one "always" term per predicate of ``psi``; deadline ``t* = a``, removed
  at ``b`` (the paper's switching rule, Section II-C).
* ``F[a,b] psi``: one "eventually" term per predicate; ``t*`` chosen in ``[a,b]`` by
  ``eventually_time``; removed at ``b`` (the paper) or at ``t*`` (``deactivate_eventually``).
* ``psi1 U[a,b] psi2``: encoded as ``G[0,t*] psi1 & F[t*,t*] psi2`` with one ``t*`` in
  ``[a,b]``; both parts are removed at ``t*`` (docs/method.md §2).  This is sufficient, not
  necessary, for the until.

A conjunction inside one operator is split into one term per predicate with the same
interval, so that Steps B and C treat it (docs/method.md §1.1, second option).  A term is active
on the closed interval ``[0, s_j]`` (``s_j`` its deactivation instant), matching the closed
interval of its operator; removing a term only raises ``H`` (Step C).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from ..lang.printer import to_text
from ..spec.types import Agent, BarrierOptions
from ..lang.syntax import Always, Eventually, Predicate, Until


class Role(StrEnum):
    """Which part of which operator a term comes from (printed by ``check``, in the
    manifest as ``role``)."""

    ALWAYS = "G"
    EVENTUALLY = "F"
    UNTIL_LEFT = "U:left"  # G[0,t*] psi1 of an until
    UNTIL_RIGHT = "U:right"  # F[t*,t*] psi2 of an until

    @property
    def is_until(self) -> bool:
        return self in (Role.UNTIL_LEFT, Role.UNTIL_RIGHT)


class Kind(StrEnum):
    """What a term asks: ``gamma >= r_des`` on ``[t*, s]`` (always) or at ``t*`` (eventually)."""

    ALWAYS = "always"
    EVENTUALLY = "eventually"


@dataclass(frozen=True)
class Term:
    operator: int  # index of the operator in the task
    role: Role
    predicate: Predicate
    kind: Kind
    a: float  # interval of the operator
    b: float
    tstar: float  # the deadline: gamma_j(t*) >= r_des
    deactivation: float  # s_j: the term is active for t <= s_j

    @property
    def text(self) -> str:
        return to_text(self.predicate)


def eventually_time(a: float, b: float, rule: str | float) -> float:
    if isinstance(rule, float):
        return rule
    return {"start": a, "mid": 0.5 * (a + b), "end": b}[rule]


def lower(agent: Agent) -> tuple[Term, ...]:
    """The terms of ``agent``'s task, in task order: the task the barrier enforces, tightened
    where it mentions a look-ahead agent (:mod:`tfcbf_gen.spec.lookahead`)."""
    opts: BarrierOptions = agent.barrier
    terms: list[Term] = []
    for i, op in enumerate(agent.enforced_task.operators):
        a, b = op.interval.a, op.interval.b
        if isinstance(op, Always):
            terms += [Term(i, Role.ALWAYS, p, Kind.ALWAYS, a, b, a, b) for p in op.psi]
        elif isinstance(op, Eventually):
            ts = eventually_time(a, b, opts.eventually_time)
            off = ts if opts.deactivate_eventually == "tstar" else b
            terms += [Term(i, Role.EVENTUALLY, p, Kind.EVENTUALLY, a, b, ts, off)
                      for p in op.psi]
        elif isinstance(op, Until):
            ts = eventually_time(a, b, opts.eventually_time)
            terms += [Term(i, Role.UNTIL_LEFT, p, Kind.ALWAYS, a, b, 0.0, ts) for p in op.left]
            terms += [Term(i, Role.UNTIL_RIGHT, p, Kind.EVENTUALLY, a, b, ts, ts)
                      for p in op.right]
    return tuple(terms)


def switching_instants(terms: tuple[Term, ...]) -> tuple[float, ...]:
    """The sorted instants s_1 < s_2 < ... at which terms are removed (Step C)."""
    return tuple(sorted({t.deactivation for t in terms}))
