#!/usr/bin/env bash
# Python side, in one venv (target/ci-venv, packages from PyPI pinned in requirements-python.txt):
#   1. the `islc` package built once from python/ (maturin, --locked, as `pip install ./python`
#      does) and installed; its pytest suite (python/tests: check, verify, open_results, README
#      example);
#   2. the clients' tests of the release binary (tests/python: islc lsp under pytest-lsp, SARIF
#      against the vendored OASIS schema, shell completions and the man page).
# Needs target/release/islc (.ci/run builds it first).
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=target/ci-venv
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
echo "==> pip install -r .ci/requirements-python.txt"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r .ci/requirements-python.txt

echo "==> maturin build --release --locked (python/)"
rm -f target/wheels/islc-*.whl
"$VENV/bin/maturin" build --release --locked -m python/Cargo.toml -i "$VENV/bin/python" --out target/wheels
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps target/wheels/islc-*.whl

echo "==> pytest python/tests (the islc package)"
(cd python/tests && "../../$VENV/bin/python" -m pytest -q -p no:cacheprovider .)

if [ ! -x target/release/islc ]; then
    cargo build --release --locked
fi
# zsh and fish check the syntax of their completion scripts (Debian packages; as root).
if { ! command -v zsh || ! command -v fish; } >/dev/null 2>&1 && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "==> apt-get install zsh fish"
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends zsh fish >/dev/null
fi
echo "==> pytest tests/python (islc lsp with pytest-lsp, SARIF schema, completions, man)"
(cd tests/python && ISLC_BIN="$PWD/../../target/release/islc" "../../$VENV/bin/python" -m pytest -q -p no:cacheprovider .)
