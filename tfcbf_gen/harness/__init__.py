"""The C closed loop: the generated folder assembled from the stages below
(:mod:`.folder`), built against the harness sources shipped here (``tfcbf_harness.c``,
``Makefile``) in a validated cache (:mod:`.build`), and run (:mod:`.run`).

Owns: compiling and running generated C on the host.
May import: :mod:`tfcbf_gen.codegen` and everything below it.
"""
