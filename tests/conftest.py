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
