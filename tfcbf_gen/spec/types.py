"""The data a spec file describes: frozen dataclasses, built by :mod:`.load`.

:class:`Spec` holds the whole file: the time grid, the constants, one :class:`Agent` per
``[[agents]]`` table (its model, task, :class:`Tuning` and :class:`BarrierOptions`), the
``[analysis]``, ``[coupling]`` and ``[design]`` tables, and the ``[safety]`` table
(:class:`~tfcbf_gen.spec.safety_table.Safety`).  Defaults are the dataclass defaults; the
``given`` sets record which keys a spec sets, so that the design step keeps them.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

from ..lang.syntax import Task
from ..models.dynamics import Model
from .safety_table import Safety


@dataclass(frozen=True)
class Tuning:
    """Controller tuning of one agent (``[defaults]``, overridable per agent)."""

    alpha: float = 1.0
    beta: float = 1.0
    mu: float = 4.0
    eta: float = 5.0
    c_tilde: float = 1.0
    delta: float | None = None  # None: "auto", estimated by [analysis].delta_method
    slack_weight: float = 1e6
    input_weight: tuple[float, ...] | float = 1.0
    # the per-agent QP constraint (tfcbf_gen.control.controller): "sampled" (default, one-step
    # condition of the zero-order-hold loop) or "continuous" (the paper's constraint (CLF))
    constraint: str = "sampled"
    sampled_step: float = 0.5  # theta in (0, 1]: fraction of the one-period ascent demanded
    given: frozenset = frozenset()  # the keys the spec sets (the design step keeps them)


@dataclass(frozen=True)
class BarrierOptions:
    """Construction choices of Step A (docs/method.md §1.6), overridable per agent."""

    gamma: str = "exponential"  # "exponential" | "linear"
    init: str = "fixed_time"  # "fixed_time" | "lindemann"
    gamma_inf_fraction: float = 0.5  # gamma_inf = fraction * r_j
    gamma0_fraction: float = -1.0  # fixed_time: gamma_0 = fraction * r_j
    lindemann_margin: float = 0.1  # lindemann: gamma_0 = h(x0) - ln(p)/eta - margin
    decay_factor: float = 1.05  # exponential: l = factor * (smallest l meeting the deadline)
    r_des: float | tuple[float, ...] = 0.0  # robustness target at t*, or one per predicate
    eventually_time: str | float = "mid"  # t* for F and U: "start" | "mid" | "end" | number
    deactivate_eventually: str = "end"  # "end" (the paper) | "tstar"
    predicate_form: str = "norm"  # "norm" | "squared"
    smoothing: float = 1e-9  # norm(e) is built as sqrt(|e|^2 + smoothing)
    given: frozenset = frozenset()  # the keys the spec sets (the design step keeps them)


# values the design step chooses when a spec leaves them out or writes "auto"
AUTO_TUNING = ("alpha", "beta", "mu", "eta", "delta")
AUTO_BARRIER = ("gamma_inf_fraction", "gamma0_fraction", "decay_factor", "r_des")


@dataclass(frozen=True)
class Analysis:
    delta_method: str = "trajectory"  # "fixed" | "analytic" | "sampled" | "trajectory"
    domain_lower: tuple[float, ...] = (-6.0, -6.0)
    domain_upper: tuple[float, ...] = (6.0, 6.0)
    samples: int = 4000  # sampled delta: Latin-hypercube samples per agent
    seed: int = 0
    k: float = 1.1  # the paper's free constant k_k > 1 (Lemma 1)
    target_factor: float = 1.1  # exact T is computed for the level target_factor * V*
    rho_grid: int = 61  # time points of the numerical rho-condition check
    delta_gradient: str = "full"  # "full" dH/dxbar (the paper) | "neighbours" block only


#: ``[design].policy``: how ``build`` chooses the values a spec leaves out
POLICIES = ("auto", "fixed")


@dataclass(frozen=True)
class DesignTargets:
    """``[design]``: targets of the design step (:mod:`tfcbf_gen.design.auto`); None = default."""

    fixed_time: float | None = None  # T_k must not exceed it (default: earliest deadline)
    residual: float | None = None  # eps_k = target_factor V*_k must not exceed it
    policy: str = "auto"  # "auto": the design step; "fixed": the fixed rules of method.md §1.4


@dataclass(frozen=True)
class Coupling:
    model: str = "none"  # "none" | "repulsion"
    gain: float = 0.3
    sigma: float = 0.5


@dataclass(frozen=True)
class Agent:
    index: int
    name: str
    model: Model
    x0: tuple[float, ...]
    u_min: tuple[float, ...]  # -inf where unbounded
    u_max: tuple[float, ...]  # +inf where unbounded
    task: Task
    task_text: str
    tuning: Tuning
    barrier: BarrierOptions
    neighbours: tuple[str, ...]  # V_k in spec order (includes the agent itself)
    safety_kappa: float | None = None  # per-agent override of [safety].kappa
    # the task the barrier enforces: ``task`` tightened for look-ahead agents
    # (tfcbf_gen.spec.lookahead), with each predicate's margin in task order; None: ``task``
    control_task: Task | None = None
    margins: tuple[float, ...] = ()

    @property
    def enforced_task(self) -> Task:
        """What the barrier enforces (``task`` unless a look-ahead agent tightened it)."""
        return self.control_task if self.control_task is not None else self.task

    @property
    def input_weight(self) -> tuple[float, ...]:
        w = self.tuning.input_weight
        return tuple(w) if isinstance(w, tuple) else (float(w),) * self.model.m


@dataclass(frozen=True)
class Spec:
    name: str
    description: str
    horizon: float
    dt: float
    integrator: str
    constants: tuple[tuple[str, tuple[float, ...] | float], ...]
    agents: tuple[Agent, ...]
    coupling: Coupling
    analysis: Analysis
    source: str  # the file's text, for hashing and messages
    path: str
    design: DesignTargets = DesignTargets()
    safety: Safety | None = None

    def agent(self, name: str) -> Agent:
        for a in self.agents:
            if a.name == name:
                return a
        raise KeyError(name)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.source.encode()).hexdigest()

    @property
    def steps(self) -> int:
        """Number of controller periods in the horizon."""
        return int(round(self.horizon / self.dt))
