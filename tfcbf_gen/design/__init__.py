"""Choosing the parameters and saying what they guarantee: the one build path
(:mod:`.pipeline`: spec -> terms -> chosen values -> H), its two policies (:mod:`.auto`,
the design step; :mod:`.fixed`, the fixed rules), the analysis of a built design
(:mod:`.analysis`: delta estimates that need no simulation, the rho condition,
non-emptiness, fixed-time bounds, the guarantee), the fixed-time maths of Lemma 1 (the
paper's closed forms and their errata, :mod:`.fixedtime_paper`; the exact bounds and the
gain design, :mod:`.fixedtime_exact`) and the sampled-loop statement (:mod:`.sampled`).

Owns: every number the theory asks for.  Knows no C, no simulator, no CLI: where the
design step needs a closed-loop measurement (the trajectory delta) the caller passes it in.
May import: :mod:`tfcbf_gen.synthesis` and everything below it.
"""
