"""The team plant of a spec: its agents' models and its ``[coupling]``, as the simulators
integrate it (:func:`tfcbf_gen.models.dynamics.team_plant`)."""

from __future__ import annotations

from ..models.dynamics import team_plant
from ..spec.types import Spec


def plant_function(spec: Spec):
    """``(x, u) -> xdot`` of the whole team of ``spec``, coupling included (stacked in spec
    order); the CasADi function ``<spec name>_plant``."""
    c = spec.coupling
    return team_plant(spec.name, [(a.name, a.model) for a in spec.agents],
                      (c.gain, c.sigma) if c.model == "repulsion" else None)
