"""tfcbf_gen: STL tasks of multi-agent systems -> time-varying fixed-time convergent control
barrier functions (Sharifi & Dimarogonas) -> embeddable C controllers.

The importable API (see the README):

    from tfcbf_gen import load_spec, build, simulate, generate, robustness
"""

__version__ = "0.1.0"

__all__ = ["__version__", "load_spec", "parse_spec", "build", "simulate", "generate",
           "robustness"]

_API = {"load_spec": "spec", "parse_spec": "spec", "build": "api", "simulate": "api",
        "generate": "api", "robustness": "api"}


def __getattr__(name: str):
    """Import on first use, so that ``tfcbf-gen --help`` does not load CasADi and SciPy."""
    if name in _API:
        from importlib import import_module
        return getattr(import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
