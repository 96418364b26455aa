"""The controller as it runs: the per-agent step (:mod:`.controller`: barrier values ->
task row -> QP), the exact one-row QP (:mod:`.qp`) and its OSQP reference and KKT check
(:mod:`.qp_reference`), the exact
multi-row QP of the hard rows (:mod:`.qpn`, :mod:`.qpn_factor`, :mod:`.safety_step`), the
Python closed loop (:mod:`.sim`), the chatter metric of its inputs (:mod:`.chatter`), and
what running the loop tells the design and the reports (:mod:`.closed_loop`: the trajectory
delta, the sampled-loop statement of a run; :mod:`.samples`: the example's recorded inputs).

Owns: the Python twin of the generated step, operation for operation.  Knows no C.
May import: :mod:`tfcbf_gen.design` and everything below it.
"""
