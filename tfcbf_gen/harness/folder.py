"""The files of a generated controller folder, assembled from the stages below: the
designed controller (:mod:`tfcbf_gen.design.auto`), the example's step inputs recorded from the
Python closed loop (:mod:`tfcbf_gen.control.samples`) and the generator
(:mod:`tfcbf_gen.codegen.generate`), which takes both as data.  ``generate`` writes these files; the
C harness builds against them."""

from __future__ import annotations

from typing import Mapping

from ..codegen.generate import DeltaLike, check_qp_data, generate_files
from ..control.samples import record_samples
from ..synthesis.barrier import Design


def controller_files(design: Design, deltas: Mapping[str, DeltaLike]) -> dict[str, bytes]:
    """Every file of the generated folder of ``design``: relative name -> content.  The QP
    data the generated step trusts is checked first (a located SpecError), before the
    Python closed loop runs on it to record the example's inputs."""
    for ab in design.agents:
        check_qp_data(ab.agent)
    samples = record_samples(design, {n: d.value for n, d in deltas.items()})
    return generate_files(design, deltas, samples)
