"""Helpers shared by the file-system hardening tests (issue 13): tests/test_hardening_writes.py,
tests/test_hardening_folders.py and tests/test_hardening_reads.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cbuild

CLI = [sys.executable, "-m", "tfcbf_gen"]
SMALL = cbuild.small_team_spec("hard_team")


def run(*args, cwd=None, timeout=300):
    """The CLI (python -m tfcbf_gen) on args, with the tests' private cache."""
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, env=cbuild.tfcbf_env(), timeout=timeout)


def small_spec_file(folder: Path) -> Path:
    """The small team's spec (SMALL) written to folder/hard_team.toml."""
    p = folder / "hard_team.toml"
    p.write_text(SMALL)
    return p


def leftovers(folder: Path) -> list[str]:
    """The temporaries (.tmp-, .new-, .old-) a write or a folder swap left in folder."""
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name or ".new-" in p.name
                  or ".old-" in p.name)
