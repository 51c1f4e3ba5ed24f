#!/usr/bin/env bash
# CI of the Python package: in a fresh virtual environment, install maturin, pytest and numpy
# from PyPI, build and install the wheel exactly as the README says (`pip install
# ./crates/python`), run the pytest suite, and lint the binding crate (it is outside the root
# workspace, so the workspace's fmt and clippy do not see it). Exits non-zero on any failure,
# including pytest's "no tests ran" (exit 5).
#
# Data: the tests read CAFM_MODEL_DIR, CAFM_CAT9_DIR and CAFM_CAT9_PHOTOS_DIR like the Rust
# tests; with CAFM_REQUIRE_DATA=1 a missing one fails instead of skipping.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
cd "$repo"

venv="$(mktemp -d "${TMPDIR:-/tmp}/cafm-python-ci.XXXXXX")"
trap 'rm -rf "$venv"' EXIT
python3 -m venv "$venv"
py="$venv/bin/python"
echo "== python: fresh venv $venv ($("$py" --version))"
# selenium drives Chromium in the viewer's browser test (test_view_browser.py).
"$py" -m pip install --quiet --disable-pip-version-check maturin pytest numpy selenium

echo "== python: pip install ./crates/python (maturin, release, abi3)"
start=$SECONDS
"$py" -m pip install --quiet --disable-pip-version-check ./crates/python
echo "   built and installed in $((SECONDS - start)) s"

echo "== python: cargo fmt --check and clippy -D warnings on crates/python"
cargo fmt --manifest-path crates/python/Cargo.toml --check
cargo clippy --manifest-path crates/python/Cargo.toml --all-targets --quiet -- -D warnings

echo "== python: pytest crates/python/tests"
rc=0
# Run from the tests folder so `import cafm` is the installed wheel, not a source folder.
# A hung test fails the step after 20 minutes instead of eating the whole CI budget.
(cd crates/python/tests && timeout 1200 "$py" -m pytest -q -rs -p no:cacheprovider .) || rc=$?
if [ "$rc" -eq 124 ]; then
  echo "python: pytest did not finish within 1200 s (a test hangs)" >&2
fi
if [ "$rc" -eq 5 ]; then
  echo "python: pytest collected no tests" >&2
  exit 1
fi
exit "$rc"
