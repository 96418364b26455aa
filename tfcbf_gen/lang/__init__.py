"""The task and expression language: the abstract syntax tree of STL tasks and of
expressions (:mod:`.syntax`), the tokenizer and the recursive-descent parser
(:mod:`.tokens`, :mod:`.parser`), the canonical printer (:mod:`.printer`,
``parse(print(tree)) == tree``), and the meaning of expressions: names, shapes and the
DCP-style curvature check (:mod:`.curvature`), evaluation into CasADi or floats
(:mod:`.expr`).

Owns: text <-> tree, and what a tree means.  Knows no spec file, no agent, no dynamics.
May import: :mod:`tfcbf_gen.errors`.
"""
