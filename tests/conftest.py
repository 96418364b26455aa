"""Make the helper modules in tests/ (e.g. cbuild) importable from the tests."""

import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository checkout (specs/ and generated/ live here)."""
    return Path(_HERE).parent


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache():
    """The whole run uses its private TFCBF_CACHE (delta estimates, harness builds), also in
    module- and session-scoped fixtures (set up before any function-scoped fixture) and in
    the CLI subprocesses the tests start: no test reads or writes ~/.cache/tfcbf_gen.  A
    TFCBF_DEBUG of the caller's shell is dropped (it turns clean errors into tracebacks,
    which the error-path tests assert are absent)."""
    import cbuild
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TFCBF_CACHE", str(cbuild.tfcbf_cache_dir()))
        mp.delenv("TFCBF_DEBUG", raising=False)
        yield
