"""The two QP back ends on the QPs the paper example actually poses (issue: Python harness,
item 2: "They agree to 1e-8 on the paper example's QPs")."""

import numpy as np
import pytest

from builds import build_fixed
from tfcbf_gen.control.controller import Controller
from tfcbf_gen.control.qp import solve_tiny
from tfcbf_gen.control.qp_reference import OsqpQP
from tfcbf_gen.control.sim import simulate
from tfcbf_gen.spec.load import load_spec

DELTA = {"r1": 1.345, "r2": 1.415, "r3": 1.415}


class Recorder:
    """A QP back end that records every instance and answers with the exact solver."""

    def __init__(self):
        self.instances = []

    def solve(self, *args):
        self.instances.append(args)
        return solve_tiny(*args)


@pytest.fixture(scope="module")
def paper_qps(repo_root):
    spec = load_spec(repo_root / "specs" / "paper_example.toml")
    design = build_fixed(spec)
    traj = simulate(design, DELTA)
    instances = []
    for b in design.agents:
        ctrl = Controller(b, DELTA[b.agent.name])
        ctrl.qp = rec = Recorder()
        for i in range(0, len(traj.t), 3):
            ctrl.step(np.concatenate([traj.x[n][i] for n in b.neighbours]), traj.t[i])
        instances += rec.instances
    return instances


def test_tiny_and_osqp_agree_on_the_paper_qps(paper_qps):
    assert len(paper_qps) > 9000
    osqp = OsqpQP(3)
    worst = 0.0
    active = 0
    for args in paper_qps:
        exact, ref = solve_tiny(*args), osqp.solve(*args)
        scale = max(1.0, float(np.max(np.abs(exact.u))))
        worst = max(worst, float(np.max(np.abs(np.asarray(ref.u) - exact.u))) / scale,
                    abs(ref.eps - exact.eps) / max(1.0, exact.eps))
        active += exact.lam > 0
    assert active > 1000, "the sample should exercise the active constraint"
    assert worst <= 1e-8, f"tiny vs OSQP differ by {worst:.3e} (relative)"
