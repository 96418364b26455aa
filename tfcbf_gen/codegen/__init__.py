"""C emission: the generated controller folder (:mod:`.generate`), float-clean CasADi C
(:mod:`.cfloat`), the build flags (:mod:`.buildflags`), the folder's README and firmware
example (:mod:`.firmware`); the hand-written runtime (``runtime/``) and the templates
(``templates/``) it copies and fills.

Owns: every byte of generated C.  Takes plain data: the designed controller, each agent's
delta, and the example's recorded step inputs, computed by the caller
(:mod:`tfcbf_gen.harness.folder`).
May import: :mod:`tfcbf_gen.synthesis` and everything below it; not :mod:`tfcbf_gen.control`,
:mod:`tfcbf_gen.design`, :mod:`tfcbf_gen.cli` or :mod:`tfcbf_gen.api` (a contract).
"""
