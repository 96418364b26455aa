"""Steps A-C of the method: a spec's tasks lowered into barrier terms (:mod:`.lowering`),
prepared (:mod:`.prepare`: predicate functions h_j over the stacked state, sup h_j,
h_j(x0), one t* for shared eventually terms) and, with the gamma parameters the design
stage chooses, built into ``H^k(xbar_k, t)`` with its exact
derivatives (:mod:`.barrier`); the hard safety rows (:mod:`.safety`); the team programs
(:mod:`.team`) and the small IPOPT maximisations they need (:mod:`.optim`,
:mod:`.interrupt`); the team plant of a spec (:mod:`.plant`); fast evaluation of CasADi
functions (:mod:`.fastfn`); the C runtime's status codes and the QP's data contract
(:mod:`.status`).

Owns: the symbolic objects.  Chooses no tuning value, knows no C, no simulator, no CLI.
May import: :mod:`tfcbf_gen.spec` and everything below it.
"""
