"""TOML + task text -> a frozen, checked :class:`~tfcbf_gen.spec.types.Spec` (the frozen
dataclasses, :mod:`.types`): every key typed, range-checked and located (:mod:`.validate`),
the model tables (:mod:`.model_table`), the tasks resolved against the agents and proved
concave (:mod:`.tasks`), the numbers of a formula (:mod:`.formulas`), the names that reach
C, files and CasADi (:mod:`.names`), the ``[safety]`` table (:mod:`.safety_table`), and the
reader (:mod:`.load`: ``load_spec``, ``parse_spec``).

Owns: what a spec file may say and what it means as data.  Builds no barrier.
May import: :mod:`tfcbf_gen.models`, :mod:`tfcbf_gen.lang`, :mod:`tfcbf_gen.io`,
:mod:`tfcbf_gen.errors`.
"""
