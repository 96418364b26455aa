"""Task regions of the paths figure against centres worked out by hand."""

from __future__ import annotations

import numpy as np

from builds import build_fixed
from tfcbf_gen.report.plot_tasks import task_regions
from tfcbf_gen.spec.load import parse_spec

SPEC = """
name = "regions"
[time]
horizon = 20.0
dt = 0.5
[defaults]
delta = 0.1
[analysis]
delta_method = "fixed"
[constants]
goal = [4.0, 1.0]
off = [0.8, 0.0]
[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 2 }
x0 = [0.0, 0.0]
task = "F[0,10](norm(a.p - goal) <= 0.5) & G[12,20](norm(b.p - off - a.p) <= 2) & G[0,20](a.x[0] <= 9)"
[[agents]]
name = "b"
model = "single_integrator"
params = { dim = 2 }
x0 = [1.0, 0.0]
task = "F[0,20](2 >= norm([3, 3] - b.p))"
"""


def test_regions_are_the_discs_of_the_norm_predicates():
    design = build_fixed(parse_spec(SPEC))
    t = np.arange(0.0, 20.5, 0.5)
    a = np.column_stack([0.1 * t, -0.2 * t])
    b = np.column_stack([1.0 + 0.3 * t, np.sin(t)])
    regions = {(r.agent, r.text): r for r in task_regions(design, t, {"a": a, "b": b})}
    assert set(regions) == {("a", "norm(a.p - goal) <= 0.5"),
                            ("a", "norm(b.p - off - a.p) <= 2"),
                            ("b", "2 >= norm([3, 3] - b.p)")}  # a.x[0] <= 9: no disc
    goal = regions[("a", "norm(a.p - goal) <= 0.5")]
    assert goal.centre == (4.0, 1.0) and goal.radius == 0.5 and not goal.relative
    assert goal.tstar == 5.0 and goal.position_at_tstar == (0.5, -1.0)
    # e = b.p - off - a.p = -(a.p - (b.p - off)): centre b.p(t*) - off at t* = 12
    rel = regions[("a", "norm(b.p - off - a.p) <= 2")]
    i = 24
    assert rel.relative and rel.radius == 2.0 and rel.tstar == 12.0
    assert np.allclose(rel.centre, (b[i, 0] - 0.8, b[i, 1]), rtol=0, atol=1e-12)
    other = regions[("b", "2 >= norm([3, 3] - b.p)")]
    assert other.centre == (3.0, 3.0) and not other.relative
