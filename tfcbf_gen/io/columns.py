"""The trajectory CSV schema: the one place its column names are spelled.

A trajectory (docs/pipeline.md §5.1) has the column ``t``, then for each agent ``A`` in spec
order ``A.x0 .. A.x{n-1}`` (states), ``A.u0 .. A.u{m-1}`` (inputs), ``A.H`` (barrier) and
``A.eps`` (slack).  The Python closed loop, the CSV reader and writer, robustness, the
figures and the command bodies take the names from here.  The C harness
(``tfcbf_gen/harness/tfcbf_harness.c``) prints the same header; ``tests/test_c_parity.py``
checks its header against :func:`spec_columns`.
"""

from __future__ import annotations

import re
from typing import Iterable

TIME = "t"
#: an agent column: the agent's name and its kind ``x<i>``, ``u<i>``, ``H`` or ``eps``
COLUMN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\.(x\d+|u\d+|H|eps)")


def state(agent: str, i: int) -> str:
    return f"{agent}.x{i}"


def input(agent: str, i: int) -> str:  # noqa: A001 - the schema's own word
    return f"{agent}.u{i}"


def barrier(agent: str) -> str:
    return f"{agent}.H"


def slack(agent: str) -> str:
    return f"{agent}.eps"


def states(agent: str, n: int) -> list[str]:
    return [state(agent, i) for i in range(n)]


def inputs(agent: str, m: int) -> list[str]:
    return [input(agent, i) for i in range(m)]


def agent_columns(agent: str, n: int, m: int) -> list[str]:
    """The columns of one agent with ``n`` states and ``m`` inputs, in file order."""
    return states(agent, n) + inputs(agent, m) + [barrier(agent), slack(agent)]


def columns(agents: Iterable[tuple[str, int, int]]) -> list[str]:
    """The whole header for ``(name, n, m)`` of each agent in spec order."""
    out = [TIME]
    for name, n, m in agents:
        out += agent_columns(name, n, m)
    return out


def spec_columns(spec) -> list[str]:
    """The header of a trajectory of ``spec`` (a :class:`tfcbf_gen.spec.types.Spec`)."""
    return columns((a.name, a.model.n, a.model.m) for a in spec.agents)


def block_indices(all_columns: Iterable[str], agent: str, kind: str) -> list[int]:
    """Positions of the ``x`` (states) or ``u`` (inputs) columns of ``agent``."""
    out = []
    for i, c in enumerate(all_columns):
        m = COLUMN.fullmatch(c)
        if m and m.group(1) == agent and m.group(2)[0] == kind and m.group(2)[1:].isdigit():
            out.append(i)
    return out
