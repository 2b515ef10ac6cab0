#!/usr/bin/env bash
# Create .venv with Python >= 3.12 and install the project with all its extras.
# Usage: bash scripts/bootstrap.sh            (installs into ./.venv)
# Safe to run again: an existing .venv is reused and brought up to date.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python() {
  local candidates=(python3.13 python3.12 python3)
  local root
  root=$(pyenv root 2>/dev/null || true)
  if [ -n "$root" ]; then
    for v in "$root"/versions/3.1[2-9]*/bin/python3; do candidates+=("$v"); done
  fi
  for c in "${candidates[@]}"; do
    if command -v "$c" >/dev/null 2>&1 || [ -x "$c" ]; then
      if "$c" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; then
        echo "$c"; return 0
      fi
    fi
  done
  return 1
}

if [ ! -x .venv/bin/python ]; then
  PY=$(find_python) || { echo "bootstrap: no Python >= 3.12 found (python3.12, python3.13 or pyenv)" >&2; exit 1; }
  echo "bootstrap: creating .venv with $PY ($("$PY" --version))"
  "$PY" -m venv .venv
fi
# pip runs again only when pyproject.toml (the dependencies, the entry points) changed since
# the last install here (the package is installed editable: its code needs no reinstall);
# remove .venv/bootstrap-stamp to force it.
stamp=$(.venv/bin/python -c 'import hashlib, sys; print(hashlib.sha256(open("pyproject.toml", "rb").read()).hexdigest(), sys.version)')
if [ "$(cat .venv/bootstrap-stamp 2>/dev/null)" != "$stamp" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
  .venv/bin/python -m pip install --quiet -e ".[all]"
  echo "$stamp" > .venv/bootstrap-stamp
fi
# Compile the numba kernels now (into __pycache__), not in the first report or test run.
.venv/bin/python -m abm.warmup || echo "bootstrap: kernel warm-up failed; they compile on first use" >&2
# The browser tests (tests/viz) drive Debian's Chromium through Playwright; a test tool's
# own browser download does not work offline, so install the system package (as root).
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "bootstrap: installing chromium (apt-get) for the browser tests"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; } \
      >/dev/null 2>&1 || echo "bootstrap: could not install chromium" >&2
  else
    echo "bootstrap: chromium not found (install it as root: apt-get install chromium)" >&2
  fi
fi
echo "bootstrap: ready ($(.venv/bin/python --version), $(.venv/bin/python -c 'import mesa; print("mesa", mesa.__version__)'))"
