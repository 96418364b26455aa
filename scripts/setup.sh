#!/usr/bin/env bash
# Install what tfcbf_gen and its tests need on a Debian machine: C compilers (gcc, clang),
# make, valgrind (instruction counts in the benchmark), then the Python package.
set -euo pipefail
cd "$(dirname "$0")/.."
need=()
for tool in gcc clang make valgrind; do
    command -v "$tool" >/dev/null 2>&1 || need+=("$tool")
done
if [ "${#need[@]}" -gt 0 ]; then
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    echo "installing ${need[*]} (apt)"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
python3 -m pip install -q -e '.[test]'
