"""Agent dynamics ``xdot = f(x) + g(x) u``: the built-in models, custom models written as
expressions, and the team plant with its coupling (:mod:`.dynamics`).

Owns: what a robot is (states, inputs, outputs, f, g).  Knows nothing of spec files: a
model is built from plain values (the spec stage reads them from TOML).
May import: :mod:`tfcbf_gen.lang`, :mod:`tfcbf_gen.io`, :mod:`tfcbf_gen.errors`.
"""
