"""``build``: the one path from a spec to the designed controller.

    spec --lower, prepare (synthesis)--> terms, h_j, sup h_j, h_j(x0)
         --choose (the policy)---------> (gamma_0, gamma_inf, l) per term, eta, alpha, beta, mu
         --build (synthesis)-----------> H^k(xbar_k, t) with dH/dx_k, dH/dxbar_k, dH/dt
         = Design (+ the design report of the "auto" policy)

The policy is ``[design] policy`` (or the ``policy`` argument): ``"auto"`` (the default) is
the design step of :mod:`tfcbf_gen.design.auto`, ``"fixed"`` the fixed rules of
:mod:`tfcbf_gen.design.fixed`.  Data flows down: nothing here calls back into a stage above
the design (the closed loop the "auto" policy may need comes in as ``trajectory_delta``).
"""

from __future__ import annotations

from ..spec.types import POLICIES, Spec
from ..errors import TfcbfError
from ..synthesis.barrier import Design, build_agent
from ..synthesis.prepare import prepare_agent, shared_eventually
from . import auto, fixed


def build(spec: Spec, policy: str | None = None,
          trajectory_delta: auto.TrajectoryDelta | None = None) -> Design:
    """The designed controller of ``spec``: Steps A-C for every agent with the values the
    policy chooses (``policy`` overrides ``[design] policy``)."""
    policy = spec.design.policy if policy is None else policy
    if policy not in POLICIES:
        raise TfcbfError(f"unknown design policy {policy!r}; expected one of "
                         f"{', '.join(map(repr, POLICIES))}")
    shared = shared_eventually(spec)  # one t* for eventually terms two agents share
    preps = {a.name: prepare_agent(spec, a, shared.get(a.name)) for a in spec.agents}
    if policy == "fixed":
        return Design(spec, tuple(build_agent(spec, a, preps[a.name],
                                              fixed.gammas(preps[a.name], a))
                                  for a in spec.agents))
    return auto.design(spec, preps, trajectory_delta)
