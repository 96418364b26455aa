"""The documentation in docs/ covers what the code accepts, and every pointer into it lands.

* every key the spec reader accepts (and every key used in specs/) is in docs/spec.md;
* every built-in model's states, inputs, outputs and parameters are in docs/spec.md;
* no file refers to a design note outside the repository, every ``docs/X.md`` that a file
  names exists, and every ``docs/method.md §N`` names a section that exists.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import tomllib
from pathlib import Path

from tfcbf_gen.models import dynamics as models
from tfcbf_gen.spec import load as spec
from tfcbf_gen.spec.types import Analysis, Coupling, DesignTargets

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SPEC_DOC = (DOCS / "spec.md").read_text()


def _documented(key: str) -> bool:
    """Listed as `key`, as a table `[key]` / `[[key]]`, or as an assignment `key = ...`."""
    return any(form in SPEC_DOC for form in (f"`{key}`", f"`[{key}]`", f"`[[{key}]]`",
                                             f"`{key} = ", f"{{ {key} = "))


def _accepted_keys() -> set[str]:
    keys = set(spec._TOP_KEYS) | spec._TUNING_KEYS | spec._BARRIER_KEYS | spec._AGENT_KEYS
    keys |= {f.name for f in dataclasses.fields(Analysis)} - {"domain_lower", "domain_upper"}
    keys |= {"domain", "lower", "upper", "horizon", "dt", "integrator"}
    keys |= {f.name for f in dataclasses.fields(Coupling)}
    keys |= {f.name for f in dataclasses.fields(DesignTargets)}
    for params in models.BUILTIN_PARAMS.values():
        keys |= set(params)
    return keys


def _spec_keys(data, out: set[str], under: str = "") -> None:
    for key, value in data.items():
        if under != "constants":  # constant names are the user's own
            out.add(key)
        if isinstance(value, dict) and key not in ("outputs",):
            _spec_keys(value, out, key)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                _spec_keys(item, out, key)


def test_every_accepted_key_is_documented():
    missing = sorted(k for k in _accepted_keys() if not _documented(k))
    assert not missing, f"keys the spec reader accepts but docs/spec.md does not list: {missing}"


def test_every_key_of_the_specs_in_the_repository_is_documented():
    keys: set[str] = set()
    for path in sorted((ROOT / "specs").glob("*.toml")) + sorted(
            (ROOT / "tests" / "specs").glob("*.toml")):
        _spec_keys(tomllib.loads(path.read_text()), keys)
    assert keys, "no spec found"
    assert not sorted(k for k in keys if not _documented(k))


def test_every_builtin_model_is_documented():
    for kind, params in models.BUILTIN_PARAMS.items():
        model = models.builtin(kind, {p: 2 for p in params})
        section = SPEC_DOC.split(f"### `{kind}`", 1)[1].split("\n### ", 1)[0]
        names = list(model.states if kind != "single_integrator" else ["x0"])
        names += list(model.inputs if kind != "single_integrator" else ["u0"])
        names += [name for name, _ in model.outputs] + list(params)
        for name in names:
            assert f"`{name}" in section, f"{kind}: {name} is not in docs/spec.md"


def _tracked_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout
    files = [ROOT / f for f in out.split()] if out else list(ROOT.rglob("*"))
    return [f for f in files if f.is_file() and f.suffix in {".py", ".md", ".toml", ".c", ".h",
                                                             ".in", ".txt", ".sh", ""}]


def test_no_pointer_leads_outside_the_repository():
    headings = {m.group(1) for m in re.finditer(r"^#{2,3} (\d+(?:\.\d+)?)\.? ",
                                                (DOCS / "method.md").read_text(), re.M)}
    bad = []
    for f in _tracked_files():
        if f.resolve() == Path(__file__).resolve():
            continue  # this file names the old notes on purpose
        text = f.read_text(errors="replace")
        rel = f.relative_to(ROOT)
        for old in ("theory.md", "architecture.md", "style.md"):
            if old in text:
                bad.append(f"{rel}: names {old}")
        for m in re.finditer(r"docs/([a-z_]+\.md)", text):
            if not (DOCS / m.group(1)).is_file():
                bad.append(f"{rel}: names docs/{m.group(1)}")
        for m in re.finditer(r"docs/method\.md §(\d+(?:\.\d+)?)", text):
            if m.group(1) not in headings:
                bad.append(f"{rel}: names docs/method.md §{m.group(1)}")
    assert not bad, "\n".join(bad)


def test_ci_runs_exactly_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    setup = readme.split("## Set-up", 1)[1].split("\n## ", 1)[0]
    commands = [line.strip() for line in setup.splitlines() if line.startswith("    ")]
    assert commands[0] == "bash scripts/setup.sh && make paper"
    test_command = commands[1]
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_command in ci, (test_command, ci)


def test_every_range_is_quoted_from_the_range_table():
    """docs/spec.md (the row of each key) and README "Parameter limits" quote the ranges of
    validate.RANGES, the table the spec reader enforces them with (issue 24 item 5)."""
    from tfcbf_gen.spec.validate import RANGES
    readme = (ROOT / "README.md").read_text()
    start = readme.index("* Parameter limits")
    limits = " ".join(readme[start:readme.index("\n* ", start + 1)].split())
    rows = SPEC_DOC.splitlines()
    for key, r in RANGES.items():
        doc_text = r.text() if r.integer else f"`{r.text()}`"
        if key in ("number", "time"):  # the rules that hold everywhere
            assert doc_text in SPEC_DOC, key
        elif key in ("R", "L", "dim", "di_dim"):  # a built-in model's params row
            name = "dim" if key == "di_dim" else key  # di_dim: a double integrator's dim
            assert any(f"`{name}" in row and doc_text in row for row in rows
                       if row.startswith("| params |")), key
        else:
            assert any(doc_text in row for row in rows if row.startswith(f"| `{key}` |")), key
        name = "dim" if key == "di_dim" else key
        readme_text = f"`{name}`: {r.text()}" if r.integer else f"`{r.text(name)}`"
        assert readme_text in limits, (key, readme_text)
