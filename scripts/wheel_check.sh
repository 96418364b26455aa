#!/usr/bin/env bash
# Prove that a wheel built from this checkout works on its own: build it, install it into a
# fresh virtual environment, and run every command from a folder outside the repository
# (so nothing can come from the source tree), the C backend and compare included.
#   bash scripts/wheel_check.sh [WORKDIR]      (default: a new temporary folder)
# Needs network access to PyPI for the dependencies (casadi, numpy, osqp, scipy, matplotlib)
# unless pip finds them in its cache.  Exits non-zero at the first failing step.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="${1:-$(mktemp -d)}"
mkdir -p "$work"
PYTHON="${PYTHON:-python3}"
step() { echo "wheel_check: $*" >&2; }

step "building the wheel from $repo"
"$PYTHON" -m venv "$work/build-env"
"$work/build-env/bin/python" -m pip install -q --disable-pip-version-check "setuptools>=68" wheel
"$work/build-env/bin/python" -m pip wheel -q --disable-pip-version-check --no-deps \
    --no-build-isolation -w "$work/dist" "$repo"
wheel="$(ls "$work"/dist/tfcbf_gen-*.whl)"
step "built $(basename "$wheel"); its harness files:"
"$work/build-env/bin/python" -m zipfile -l "$wheel" | grep "tfcbf_gen/harness/" >&2

step "installing it into a fresh venv"
"$PYTHON" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --disable-pip-version-check "$wheel"

run="$work/run"
rm -rf "$run"
mkdir -p "$run"
cp "$repo/specs/paper_example.toml" "$run/spec.toml"
cd "$run"
export TFCBF_CACHE="$work/cache"
tool="$work/venv/bin/tfcbf-gen"
step "the package imported is $("$work/venv/bin/python" -c 'import tfcbf_gen; print(tfcbf_gen.__file__)')"
"$tool" --version
"$tool" check spec.toml >/dev/null
"$tool" bounds spec.toml --json >/dev/null
"$tool" generate spec.toml -o c_out
"$tool" generate spec.toml -o c_out --check
"$tool" simulate spec.toml -o py.csv --plots plots
"$tool" simulate spec.toml --backend c -o c.csv
"$tool" compare spec.toml
"$tool" robustness spec.toml py.csv
"$tool" plot c.csv --spec spec.toml -o plots_c
step "every command ran from $run with the installed wheel"
