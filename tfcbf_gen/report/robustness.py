r"""STL robustness of every agent's task on a sampled trajectory (the offline monitor).

This reads the STL AST (:mod:`tfcbf_gen.lang.syntax`) and the sampled states only; it never looks
at a barrier ``H``, so it is an independent check of what the controllers achieved.

Discrete-time quantitative semantics of the paper's fragment, evaluated at ``t = 0`` on the
samples ``t_i`` of the trajectory, all intervals closed:

    predicate  lhs <= rhs :  rho(t_i) = rhs - lhs          (exact norms, no smoothing)
               lhs >= rhs :  rho(t_i) = lhs - rhs
    psi = nu_1 & ... & nu_q :  rho_psi(t_i) = min_l rho_{nu_l}(t_i)

    G[a,b] psi :  min_{a <= t_i <= b} rho_psi(t_i)
    F[a,b] psi :  max_{a <= t_i <= b} rho_psi(t_i)
    (psi1) U[a,b] (psi2) :
        max_{a <= t_i <= b} min( rho_psi2(t_i), min_{0 <= t_l <= t_i} rho_psi1(t_l) )

    phi = op_1 & ... & op_r :  min_j rho_{op_j}

The until is the *non-strict* one: ``psi1`` must also hold at the instant ``t_i`` where
``psi2`` is reached (the range of ``t_l`` includes ``t_i``).  This is the semantics under
which ``(psi1) U[a,b] (psi2)`` implies ``G[0,t'] psi1 & F[t',t'] psi2`` for some ``t'``, the
reading the barrier construction relies on.

Sample times are matched to interval ends with a tolerance of ``1e-9 * dt`` (``dt`` the
spacing of the samples), so ``t = 15`` is inside ``[15, 90]`` although ``1500 * 0.01`` is
not exactly 15 in binary.  An interval that holds no sample is a :class:`SpecError`.

Every value the monitor evaluates (the times and the states of the spec's agents) must be
finite: a NaN or infinite one is a :class:`SpecError` naming the column and the sample, not a
verdict (a CSV is refused earlier, by :func:`tfcbf_gen.io.trajio.read_csv`, at its line).
The barrier ``H`` is never read, so its ``inf`` (no term active) is no concern here.
:func:`robustness_json` writes a NaN robustness (an operator that is not covered, below) as
``null`` so that the JSON stays standard.

Coverage.  An operator is decided by the samples of :func:`needed_time` (``[a, b]``, from
``0`` for an until).  When the trajectory does not reach back to its start or forward to its
end (a run cut short), the operator is *not covered*: its robustness is unknown (NaN, JSON
``null``, ``"covered": false``), and the task is *undetermined* (``satisfied`` is ``None``,
JSON ``null``, with a ``reason``) -- unless another, covered operator is already negative,
which makes the task violated whatever the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import singledispatch
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np

from ..io import columns as schema
from ..errors import Location, SpecError
from ..lang.expr import NUMPY, evaluate
from ..io.jsonio import json_ready
from ..lang.printer import format_number, to_text
from ..spec.types import Agent, Spec
from ..lang.syntax import Always, Eventually, Interval, Name, Predicate, Psi, Until
from ..io.trajio import Table

if TYPE_CHECKING:  # pragma: no cover
    from ..control.sim import Trajectory

TIME_TOLERANCE = 1e-9  # relative to the sample spacing


@dataclass(frozen=True)
class OperatorRobustness:
    text: str  # the operator in canonical form (printer.to_text)
    robustness: float  # NaN when the trajectory does not cover the operator's time
    covered: bool = True


@dataclass(frozen=True)
class AgentRobustness:
    name: str
    robustness: float  # min over the operators of the task; NaN when undetermined
    satisfied: bool | None  # robustness >= 0; None: undetermined (see reason)
    operators: tuple[OperatorRobustness, ...]
    reason: str = ""  # why satisfied is None


@dataclass(frozen=True)
class _Samples:
    """What the semantics reads: sample times, per-agent states, constants, tolerance."""

    t: np.ndarray  # (N,)
    states: Mapping[str, np.ndarray]  # agent -> (N, n)
    constants: Mapping[str, np.ndarray]
    tol: float
    agent: Agent  # whose task is being evaluated (for error locations)
    spec: Spec


# ---------------------------------------------------------------------------- public API


def robustness(spec: Spec, data: "Table | Trajectory") -> dict[str, AgentRobustness]:
    """Robustness of each agent's task at ``t = 0`` on ``data`` (a CSV table or a simulated
    trajectory), in spec order."""
    t, states = _states(spec, data)
    _check_finite(spec, data, t, states)
    dt = float(np.median(np.diff(t))) if t.size > 1 else spec.dt
    tol = TIME_TOLERANCE * dt
    constants = {k: np.asarray(v, dtype=float) for k, v in spec.constants}
    out: dict[str, AgentRobustness] = {}
    for agent in spec.agents:
        s = _Samples(t, states, constants, tol, agent, spec)
        ops, missing = [], []
        for op in agent.task.operators:
            start, end = needed_time(op)
            if t[0] <= start + tol and t[-1] >= end - tol:
                ops.append(OperatorRobustness(to_text(op), _operator(op, s)))
            else:
                ops.append(OperatorRobustness(to_text(op), math.nan, covered=False))
                missing.append(f"{to_text(op)} needs samples on [{format_number(start)}, "
                               f"{format_number(end)}]")
        out[agent.name] = _verdict(agent.name, tuple(ops), missing, t)
    return out


def needed_time(op) -> tuple[float, float]:
    """The time span whose samples decide ``op``: ``[a, b]``, or ``[0, b]`` for an until
    (psi1 must hold from t = 0 on)."""
    a = 0.0 if isinstance(op, Until) else op.interval.a
    return a, op.interval.b


def _verdict(name: str, ops: tuple[OperatorRobustness, ...], missing: list[str],
             t: np.ndarray) -> AgentRobustness:
    """A task with an uncovered operator is undetermined, unless a covered operator is
    already violated (then the minimum is negative whatever the rest)."""
    rho = min((o.robustness for o in ops), default=math.inf)
    if any(math.isnan(o.robustness) for o in ops):
        rho = math.nan
    if not missing:
        return AgentRobustness(name, rho, bool(rho >= 0.0), ops)
    if any(o.covered and o.robustness < 0.0 for o in ops):
        return AgentRobustness(name, math.nan, False, ops,
                               "violated by a covered operator; the others are not covered")
    reason = (f"the trajectory covers t = {t[0]:g} .. {t[-1]:g} s only; "
              + "; ".join(missing))
    return AgentRobustness(name, math.nan, None, ops, reason)


def robustness_json(result: Mapping[str, AgentRobustness]) -> dict:
    """The ``robustness --json`` document (docs/pipeline.md §5); non-finite values -> null."""
    return json_ready({"agents": {
        name: {"robustness": r.robustness,
               "satisfied": r.satisfied,
               **({"reason": r.reason} if r.reason else {}),
               "operators": [{"text": o.text, "robustness": o.robustness,
                              **({} if o.covered else {"covered": False})}
                             for o in r.operators]}
        for name, r in result.items()}})


# ------------------------------------------------------------------------ reading states


def _states(spec: Spec, data) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if isinstance(data, Table):
        return _table_states(spec, data)
    if hasattr(data, "t") and hasattr(data, "x"):  # sim.Trajectory (not imported: casadi)
        return _trajectory_states(spec, data)
    raise TypeError(f"expected a trajio.Table or a sim.Trajectory, got {type(data).__name__}")


def _table_states(spec: Spec, table: Table) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    where = table.path or "trajectory"
    states = {}
    for a in spec.agents:
        names = schema.states(a.name, a.model.n)
        missing = [c for c in names if c not in table.columns]
        if missing:
            exc = SpecError("line 1", f"the trajectory has no column '{missing[0]}': agent "
                                      f"'{a.name}' has {a.model.n} states, columns "
                                      f"{names[0]} .. {names[-1]} are needed")
            exc.filename = where  # the CSV's name, not the spec's
            raise exc
        states[a.name] = np.column_stack([table.column(c) for c in names])
    return np.asarray(table.column(schema.TIME), dtype=float), states


def _check_finite(spec: Spec, data, t: np.ndarray, states: Mapping[str, np.ndarray]) -> None:
    """Refuse a NaN or infinite time or state: it would make a verdict of nothing."""
    filename = getattr(data, "path", None) or None  # a Table's CSV; a Trajectory has none
    series = [(schema.TIME, t[:, None])] + [(a.name, states[a.name]) for a in spec.agents]
    for name, values in series:
        bad = ~np.isfinite(values)
        if bad.any():
            i, j = (int(v[0]) for v in np.nonzero(bad))
            column = name if name == schema.TIME else schema.state(name, j)
            when = "" if name == schema.TIME else f" (t = {t[i]:g})"
            exc = SpecError(f"sample {i}{when}", f"{column} = {float(values[i, j])!r}: the "
                                                 "trajectory must be finite to be judged")
            exc.filename = filename
            raise exc


def _trajectory_states(spec: Spec, traj) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    t = np.asarray(traj.t, dtype=float)
    states = {}
    for a in spec.agents:
        if a.name not in traj.x:
            raise SpecError("trajectory", f"the trajectory has no states of agent '{a.name}'")
        x = np.asarray(traj.x[a.name], dtype=float).reshape(t.size, -1)
        if x.shape[1] != a.model.n:
            raise SpecError("trajectory", f"agent '{a.name}' has {a.model.n} states, the "
                                          f"trajectory gives {x.shape[1]}")
        states[a.name] = x
    return t, states


# -------------------------------------------------------------------------- the semantics


def predicate_robustness(pred: Predicate, s: _Samples) -> np.ndarray:
    """``rho_nu(t_i)`` for every sample: ``rhs - lhs`` (``<=``) or ``lhs - rhs`` (``>=``)."""
    lookup = _lookup(s)
    with np.errstate(all="ignore"):
        lhs = evaluate(pred.lhs, NUMPY, lookup)
        rhs = evaluate(pred.rhs, NUMPY, lookup)
        rho = (rhs - lhs if pred.op == "<=" else lhs - rhs)[:, 0]
    return np.broadcast_to(rho, s.t.shape).astype(float)


def psi_robustness(psi: Psi, s: _Samples) -> np.ndarray:
    """``rho_psi(t_i) = min_l rho_{nu_l}(t_i)``, elementwise (NaN propagates)."""
    return np.minimum.reduce([predicate_robustness(p, s) for p in psi])


def _lookup(s: _Samples) -> Callable:
    def lookup(node):
        if isinstance(node, Name):
            return NUMPY.constant(s.constants[node.name])
        x = s.states[node.agent]
        idx = s.spec.agent(node.agent).model.output_indices(node.output)
        return NUMPY.samples(x[:, list(idx)])
    return lookup


def _window(interval: Interval, s: _Samples, op) -> np.ndarray:
    """Boolean mask of the samples with ``a <= t_i <= b`` (closed, with tolerance)."""
    inside = (s.t >= interval.a - s.tol) & (s.t <= interval.b + s.tol)
    if not inside.any():
        a = s.agent
        loc = Location(f"agents[{a.index}].task", a.task_text, *interval.span) \
            if interval.span[1] > interval.span[0] else f"agents[{a.index}].task"
        raise SpecError(loc, f"the interval [{format_number(interval.a)},"
                             f"{format_number(interval.b)}] of {to_text(op)} holds no sample "
                             f"of the trajectory (samples from t = {s.t[0]:g} to "
                             f"t = {s.t[-1]:g} s)")
    return inside


def _reduce(fn, values: np.ndarray) -> float:
    return float(math.nan if np.isnan(values).any() else fn(values))


@singledispatch
def _operator(op, s: _Samples) -> float:
    raise TypeError(f"not an STL operator of the fragment: {type(op).__name__}")


@_operator.register
def _(op: Always, s: _Samples) -> float:
    return _reduce(np.min, psi_robustness(op.psi, s)[_window(op.interval, s, op)])


@_operator.register
def _(op: Eventually, s: _Samples) -> float:
    return _reduce(np.max, psi_robustness(op.psi, s)[_window(op.interval, s, op)])


@_operator.register
def _(op: Until, s: _Samples) -> float:
    inside = _window(op.interval, s, op)
    left = psi_robustness(op.left, s)
    right = psi_robustness(op.right, s)
    # min over 0 <= t_l <= t_i of rho_psi1(t_l): a running minimum from t = 0 on
    # (samples before t = 0, if any, are outside [0, t_i]).
    left = np.where(s.t >= -s.tol, left, np.inf)
    running = np.minimum.accumulate(left)  # NaN propagates forward
    return _reduce(np.max, np.minimum(right, running)[inside])

