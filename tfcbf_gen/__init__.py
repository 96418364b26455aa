"""tfcbf_gen: STL tasks of multi-agent systems -> time-varying fixed-time convergent control
barrier functions (Sharifi & Dimarogonas) -> embeddable C controllers.

The importable API (see the README):

    from tfcbf_gen import load_spec, build, simulate, generate, robustness
"""

__version__ = "0.1.0"

from .spec import load_spec, parse_spec  # noqa: E402
from .api import build, generate, robustness, simulate  # noqa: E402

__all__ = ["__version__", "load_spec", "parse_spec", "build", "simulate", "generate",
           "robustness"]
