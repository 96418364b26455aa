"""The package's stages and their import contracts (docs/pipeline.md).

The contracts live in pyproject.toml (``[tool.importlinter]``) and are checked by
import-linter's ``lint-imports``: each stage imports only the stages below it, ``codegen``
takes plain data (no controller, design step or CLI), ``models`` knows no spec file, and no
import cycle exists anywhere in the package.  The planted-import tests run ``lint-imports``
on a copy of the package with one forbidden import added, and check that it fails naming it:
a contract that cannot fail would pass them too.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tfcbf_gen"
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
LAYERS = next(c for c in CONFIG["contracts"] if c["type"] == "layers")["layers"]

# The only modules directly under tfcbf_gen/; everything else lives in a stage folder.
TOP_MODULES = {"__init__", "__main__", "api", "errors"}
LINT = ("import sys; from importlinter.cli import lint_imports_command; "
        "sys.exit(lint_imports_command())")


def lint(cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    """``lint-imports`` with the pyproject.toml of ``cwd``, importing the package from
    ``pythonpath`` (a copy) when given."""
    env = None if pythonpath is None else {**os.environ, "PYTHONPATH": str(pythonpath)}
    return subprocess.run([sys.executable, "-c", LINT, "--no-cache", "--no-logo"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_every_contract_is_kept():
    r = lint(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout
    for contract in CONFIG["contracts"]:
        assert re.search(re.escape(contract["name"]) + r"\s*KEPT", r.stdout), contract["name"]


def test_the_layout_is_stage_folders():
    """Only the facade, the errors and the entry points sit directly under tfcbf_gen/; every
    other Python file is in a stage folder that the layers contract lists and that says, in
    its docstring, what it owns and what it may import."""
    top = {p.stem for p in PACKAGE.glob("*.py")}
    assert top <= TOP_MODULES, sorted(top - TOP_MODULES)
    stages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    listed = {name.removeprefix("tfcbf_gen.") for name in LAYERS}
    assert stages <= listed, f"stage folders not in the layers contract: {stages - listed}"
    assert listed - stages == {"api", "errors"}, listed - stages
    for stage in stages:
        doc = ast.get_docstring(ast.parse((PACKAGE / stage / "__init__.py").read_text()))
        assert doc and "Owns:" in doc, f"tfcbf_gen/{stage}/__init__.py has no docstring"
        assert "May import" in doc or stage == "cli", stage
    for path in PACKAGE.rglob("*.py"):
        assert path.parent == PACKAGE or path.parent.parent == PACKAGE, \
            f"{path.relative_to(ROOT)}: one folder level only"


@pytest.fixture(scope="module")
def copy_root(tmp_path_factory) -> Path:
    """An importable copy of the package (Python files only) with the project's config."""
    root = tmp_path_factory.mktemp("planted")
    shutil.copytree(PACKAGE, root / "tfcbf_gen", ignore=lambda d, names: [
        n for n in names if not (n.endswith(".py") or (Path(d) / n).is_dir())
        or n == "__pycache__"])
    shutil.copy(ROOT / "pyproject.toml", root / "pyproject.toml")
    return root


# (file of the copy, the import planted at its end, the contract that must break, the text
# that names the planted import in the report)
PLANTED = [
    ("codegen/generate.py", "from ..control import sim", "codegen takes the designed",
     "tfcbf_gen.codegen.generate -> tfcbf_gen.control.sim"),
    ("codegen/firmware.py", "from ..design import analysis", "codegen takes the designed",
     "tfcbf_gen.codegen.firmware -> tfcbf_gen.design.analysis"),
    ("models/dynamics.py", "from ..spec import load", "models know nothing of spec files",
     "tfcbf_gen.models.dynamics -> tfcbf_gen.spec.load"),
    ("design/analysis.py", "from ..control import sim", "Each stage imports only",
     "tfcbf_gen.design.analysis -> tfcbf_gen.control.sim"),
    ("io/fsio.py", "from ..report import texts", "Each stage imports only",
     "tfcbf_gen.io.fsio -> tfcbf_gen.report.texts"),
    ("report/texts.py", "from .. import api", "Each stage imports only",
     "tfcbf_gen.report.texts -> tfcbf_gen.api"),
    ("lang/syntax.py", "from . import printer", "No import cycle", "printer"),
]


@pytest.mark.parametrize("where, line, contract, named", PLANTED,
                         ids=[p[0] + ":" + p[1].split()[-1] for p in PLANTED])
def test_a_planted_forbidden_import_breaks_its_contract(copy_root, where, line, contract,
                                                        named):
    target = copy_root / "tfcbf_gen" / where
    original = target.read_text()
    try:
        # inside a function, as the package's lazy imports are: they count all the same
        target.write_text(original + f"\n\ndef _planted():\n    {line}\n")
        r = lint(copy_root, pythonpath=copy_root)
    finally:
        target.write_text(original)
    assert r.returncode == 1, r.stdout + r.stderr
    broken = r.stdout[r.stdout.index("Broken contracts"):]
    assert contract in broken, r.stdout
    assert named in broken, r.stdout


def test_the_delta_cache_key_hashes_every_stage():
    """The trajectory-delta cache is keyed by the package's source: every stage's files,
    not only the folder of the module that computes the key."""
    from tfcbf_gen.control.closed_loop import package_sources
    hashed = {rel for rel, _ in package_sources()}
    on_disk = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}
    assert hashed == on_disk
    assert {"lang/syntax.py", "design/auto.py", "codegen/generate.py", "api.py"} <= hashed


def test_help_loads_neither_casadi_nor_scipy_and_the_cli_package_runs():
    code = ("import sys, runpy; sys.argv = ['tfcbf-gen', '--help']\n"
            "try:\n    runpy.run_module('tfcbf_gen', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('casadi', 'scipy'))\n"
            "print('HEAVY', heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "HEAVY []" in r.stdout, r.stdout + r.stderr
    r = subprocess.run([sys.executable, "-m", "tfcbf_gen.cli", "--version"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and "tfcbf" in (r.stdout + r.stderr), r.stdout + r.stderr
