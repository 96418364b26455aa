"""tfcbf_gen: STL tasks of multi-agent systems -> time-varying fixed-time convergent control
barrier functions (Sharifi & Dimarogonas) -> embeddable C controllers.

Library use::

    from tfcbf_gen import load_spec, build, deltas, simulate, generate, robustness
    spec = load_spec("specs/paper_example.toml")   # Spec; bad input raises SpecError
    design = build(spec)                           # Design: H^k(xbar, t) per agent (Steps A-C)
    d = deltas(design)                             # {agent: DeltaEstimate} the controllers use
    traj = simulate(design)                        # Trajectory: the Python closed loop
    folder = generate(design, "out/paper_c")       # the C controller folder (a Path)
    result = robustness(spec, traj)                # {agent: AgentRobustness}
    print(result["r1"].robustness, result["r1"].satisfied)

Functions (each takes a Spec or a spec path where it says ``spec``, and a Design or
anything ``build`` takes where it says ``design``):

* ``load_spec(path)`` / ``parse_spec(text, path)`` -> ``Spec`` (frozen dataclasses).
* ``build(spec)`` -> ``Design``: one ``AgentBarrier`` per agent with its terms, switching
  instants and the CasADi function ``(xbar, t, mask) -> (H, dH/dx_k, dH/dxbar, dH/dt)``.
  ``build(spec, policy="fixed")``: the fixed rules instead of the design step (the spec's
  ``[design] policy`` otherwise).
* ``deltas(design, qp="tiny")`` -> ``{agent: DeltaEstimate(method, value, note)}``.
* ``simulate(design, qp="tiny", delta=None, progress=False)`` -> ``Trajectory`` with
  ``t`` (N,), and per agent ``x`` (N, n), ``u`` (N, m), ``H`` (N,), ``eps`` (N,); a diverging
  loop raises ``Diverged``.
* ``generate(design, out=None, delta=None)`` -> the folder written (default
  ``generated/<name>``).
* ``robustness(spec, trajectory)`` -> ``{agent: AgentRobustness(name, robustness,
  satisfied, operators)}``; ``trajectory`` is a ``Trajectory`` or a CSV read with
  ``tfcbf_gen.io.trajio.read_csv``.

``delta`` (simulate, generate) maps every agent to a number or a ``DeltaEstimate``; by
default ``deltas(design, qp)``.

Errors: every error raised on purpose is a ``tfcbf_gen.errors.TfcbfError``; ``SpecError``
carries a location (TOML path, span in a formula). Reports as the command line prints them:
``tfcbf_gen.report.texts``; the C closed loop: ``tfcbf_gen.harness.run``. Documentation: docs/ in
the repository (spec reference, method, architecture, C API).
"""

__version__ = "0.1.0"

_API = {"load_spec": "spec.load", "parse_spec": "spec.load", "build": "api", "deltas": "api",
        "simulate": "api", "generate": "api", "robustness": "api"}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    """Import on first use, so that ``tfcbf-gen --help`` does not load CasADi and SciPy."""
    if name in _API:
        from importlib import import_module
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    """The lazy names too, so that ``help(tfcbf_gen)`` lists the functions."""
    return sorted(set(globals()) | set(_API))
