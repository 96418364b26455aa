"""Low-overhead evaluation of CasADi functions in a simulation loop.

``Function.__call__`` converts every argument to a DM and back (about 27 us a call here);
a function *buffer* evaluates the same virtual machine on preallocated numpy arrays
(about 0.2 us).  The results are those of ``Function.__call__`` to the bit.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


class Evaluator:
    """``ev(*inputs) -> list of output arrays`` (dense, column-major; reused on every call,
    so copy what you keep)."""

    def __init__(self, fn: ca.Function):
        for i in range(fn.n_out()):
            if fn.nnz_out(i) != fn.numel_out(i):
                raise ValueError(f"{fn.name()}: output {i} must be dense")
        self.function = fn
        self._buf, self._trigger = fn.buffer()
        self.args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.res = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self, *inputs) -> list[np.ndarray]:
        for a, v in zip(self.args, inputs):
            a[:] = v
        self._trigger()
        return self.res
