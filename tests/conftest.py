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


@pytest.fixture(autouse=True)
def _isolated_cache(monkeypatch):
    """Every test runs with the run's private TFCBF_CACHE (delta estimates, harness builds),
    also in the CLI subprocesses it starts: no test reads or writes ~/.cache/tfcbf_gen."""
    import cbuild
    monkeypatch.setenv("TFCBF_CACHE", str(cbuild.tfcbf_cache_dir()))
