"""The fixed rules as the tests build with them: the one build path with ``policy="fixed"``
(``[design] policy``), the values of docs/method.md §1.4-§1.5 without the design step."""

import tfcbf_gen


def build_fixed(spec):
    """``tfcbf_gen.build(spec, policy="fixed")``: a Spec or a spec path."""
    return tfcbf_gen.build(spec, policy="fixed")
