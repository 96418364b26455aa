"""The ``[safety]`` table: separation between agents and circular obstacles (checked here,
built into hard CBF rows by :mod:`tfcbf_gen.synthesis.safety`).

    [safety]
    min_distance = 0.6                                    # |p_i - p_j| >= 0.6, every pair
    kappa = 2.0                                           # dh/dt >= -kappa h
    obstacles = [ { center = [0.0, 0.0], radius = 0.5 } ]  # |p_i - center| >= radius

``[[agents]] safety_kappa`` overrides ``kappa`` for one agent.  Every agent needs an
output ``p`` of one common size; the initial states must satisfy every constraint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..errors import SpecError
from .validate import bounded, check_keys, in_range, numbers, positive, table


@dataclass(frozen=True)
class Obstacle:
    center: tuple[float, ...]
    radius: float


@dataclass(frozen=True)
class Safety:
    """``[safety]``: hard separation and obstacle constraints (:mod:`tfcbf_gen.synthesis.safety`)."""

    min_distance: float  # |p_i - p_j| >= min_distance for every pair (0: no pair rows)
    kappa: float  # class-K gain: dh/dt >= -kappa h (each agent takes half of a pair's)
    obstacles: tuple[Obstacle, ...]


def read_safety(raw, agents_raw: list, agents: tuple):
    """(Safety, agents with safety_kappa and the sensing neighbourhood) from the table."""
    t = table(raw, "safety")
    check_keys(t, "safety", {"min_distance", "kappa", "obstacles"})
    dist = in_range(positive(t.get("min_distance", 0.0), "safety.min_distance", strict=False),
                    "min_distance", "safety.min_distance")
    kappa = in_range(positive(t.get("kappa", 1.0), "safety.kappa"), "kappa", "safety.kappa")
    dims = set()
    for a in agents:
        if "p" not in dict(a.model.outputs):
            raise SpecError(f"agents[{a.index}]", f"agent '{a.name}' has no output 'p': "
                                                  "[safety] keeps positions apart, so every "
                                                  "agent needs a position output p")
        dims.add(len(a.model.output_indices("p")))
    if len(dims) != 1:
        raise SpecError("safety", f"the agents' positions p have different sizes "
                                  f"{sorted(dims)}; separation needs one size")
    dim = dims.pop()
    obs_raw = t.get("obstacles", [])
    if not isinstance(obs_raw, list):
        raise SpecError("safety.obstacles", "expected a list of { center, radius } tables")
    obstacles = []
    for i, o in enumerate(obs_raw):
        w = f"safety.obstacles[{i}]"
        o = table(o, w)
        check_keys(o, w, {"center", "radius"})
        if "center" not in o or "radius" not in o:
            raise SpecError(w, "needs both 'center' and 'radius'")
        center = bounded(numbers(o["center"], f"{w}.center"), f"{w}.center")
        if len(center) != dim:
            raise SpecError(f"{w}.center", f"has {len(center)} components but the positions "
                                           f"p have {dim}")
        radius = in_range(positive(o["radius"], f"{w}.radius"), "radius", f"{w}.radius")
        obstacles.append(Obstacle(center, radius))
    out = []
    for a, a_raw in zip(agents, agents_raw):
        k = None
        if "safety_kappa" in a_raw:
            w = f"agents[{a.index}].safety_kappa"
            k = in_range(positive(a_raw["safety_kappa"], w), "safety_kappa", w)
        # the sensing neighbourhood: every agent's position (pairs are all pairs)
        out.append(replace(a, safety_kappa=k,
                           neighbours=tuple(b.name for b in agents
                                            if b.name in a.neighbours or dist > 0)))
    _check_initial(out, dist, obstacles)
    return Safety(dist, kappa, tuple(obstacles)), tuple(out)


def _position(a):
    """The control point at x0 (the position, or q of a look-ahead model)."""
    return [float(c) for c in a.model.control_point(a.x0)]


def _check_initial(agents, dist, obstacles) -> None:
    """Every hard row holds at x0: on the control points, distances grown by the offsets
    (tfcbf_gen.synthesis.safety)."""
    for i, a in enumerate(agents):
        p, grown = _position(a), " (control points, grown by the look-ahead offsets)"
        for j in range(i + 1, len(agents)):
            b = agents[j]
            d = math.dist(p, _position(b))
            need = dist + a.model.offset + b.model.offset
            if dist > 0 and d < need:
                raise SpecError(f"agents[{b.index}].x0", f"starts {d:.6g} from agent "
                                f"'{a.name}', closer than [safety].min_distance = {dist:g}"
                                + (f" + {need - dist:g}{grown}" if need > dist else ""))
        for k, o in enumerate(obstacles):
            d = math.dist(p, o.center)
            need = o.radius + a.model.offset
            if d < need:
                raise SpecError(f"agents[{a.index}].x0", f"starts {d:.6g} from the centre of "
                                f"safety.obstacles[{k}], inside its radius {o.radius:g}"
                                + (f" + {a.model.offset:g}{grown}" if a.model.offset else ""))
