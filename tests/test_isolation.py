"""The suite's cache isolation (conftest._isolated_cache): module-scoped fixtures, tests and
subprocesses all see the run's private TFCBF_CACHE, never ~/.cache/tfcbf_gen."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import cbuild


@pytest.fixture(scope="module")
def seen_by_a_module_fixture():
    return os.environ.get("TFCBF_CACHE")


def test_module_fixtures_tests_and_subprocesses_use_the_private_cache(seen_by_a_module_fixture):
    private = str(cbuild.tfcbf_cache_dir())
    home = str(Path.home() / ".cache")
    assert seen_by_a_module_fixture == private == os.environ["TFCBF_CACHE"]
    assert not private.startswith(home)
    out = subprocess.run([sys.executable, "-c", "import os; print(os.environ['TFCBF_CACHE'])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == private
