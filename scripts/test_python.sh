#!/usr/bin/env bash
# Python bindings: installs ./python[test] into a fresh virtualenv exactly as a user would
# (pip builds the Rust extension with maturin from PyPI), runs the pytest suite (which
# executes the notebook and stubtest) with the cross-crate tests of tests/python, and
# stubtest once more on its own.
# Usage: bash scripts/test_python.sh    (reuses $CARGO_TARGET_DIR if set; $PYTHON picks the interpreter)
set -euo pipefail
cd "$(dirname "$0")/.."
root="$PWD"

python="${PYTHON:-python3}"
venv="$(mktemp -d "${TMPDIR:-/tmp}/softtouch-venv.XXXXXX")"
trap 'rm -rf "$venv"' EXIT

echo "==> fresh virtualenv in $venv ($("$python" --version))"
"$python" -m venv "$venv"
# shellcheck disable=SC1091
. "$venv/bin/activate"
python -m pip install --quiet --upgrade pip

echo "==> pip install ./python[test] (builds the extension; CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-<default>})"
python -m pip install --quiet "$root/python[test]"

# Run from outside the source tree so the installed package (not python/src) is tested.
cd "$venv"
echo "==> pytest"
MPLBACKEND=Agg python -m pytest -q -p no:cacheprovider "$root/python/tests" "$root/tests/python"

echo "==> stubtest"
python -m mypy.stubtest softtouch._softtouch
python -m mypy.stubtest softtouch
