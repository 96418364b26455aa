#!/usr/bin/env bash
# Set up tfcbf_gen on a Debian machine, with its stock Python:
#   1. the system packages the tool and its tests need (apt, only those missing; waits for
#      the apt lock instead of failing when another apt runs);
#   2. a project virtual environment in .venv (Debian's python3 is "externally managed":
#      pip refuses to install into it);
#   3. the package in editable mode with its test dependencies, into .venv.
# Afterwards use .venv/bin/python (or `source .venv/bin/activate`); the Makefile does.
# Environment: PYTHON (default python3) creates the venv; APT_LOCK_TIMEOUT (default 600 s).
set -euo pipefail
cd "$(dirname "$0")/.."

# C compilers and make (the C harness, the build tests), valgrind (instruction counts in the
# benchmark), the Arm cross toolchain, newlib and QEMU (the emulated Cortex-M4 tests), and
# python3-venv (step 2).
APT_PACKAGES=(gcc clang make valgrind gcc-arm-none-eabi libnewlib-arm-none-eabi
              qemu-system-arm python3-venv)
PYTHON="${PYTHON:-python3}"
LOCK_TIMEOUT="${APT_LOCK_TIMEOUT:-600}"

missing=()
if command -v dpkg-query >/dev/null 2>&1; then
    for pkg in "${APT_PACKAGES[@]}"; do
        dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" \
            || missing+=("$pkg")
    done
else
    echo "setup: no dpkg here; install these yourself: ${APT_PACKAGES[*]}" >&2
fi
if [ "${#missing[@]}" -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    echo "setup: installing ${missing[*]} (apt; waits up to ${LOCK_TIMEOUT} s for the lock)"
    $SUDO apt-get -o DPkg::Lock::Timeout="$LOCK_TIMEOUT" update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get -o DPkg::Lock::Timeout="$LOCK_TIMEOUT" \
        install -y -qq "${missing[@]}" >/dev/null
fi

if [ ! -x .venv/bin/python ]; then
    echo "setup: creating the virtual environment .venv ($("$PYTHON" --version 2>&1))"
    "$PYTHON" -m venv .venv
fi
echo "setup: installing tfcbf_gen and its test dependencies into .venv"
.venv/bin/python -m pip install -q --disable-pip-version-check -e '.[test]'
echo "setup: done; run the tests with: .venv/bin/python -m pytest -q"
