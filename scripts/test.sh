#!/usr/bin/env bash
# The test suite: set up .venv, lint, then run every test.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
.venv/bin/ruff check src tests
exec .venv/bin/python -m pytest -q "$@"
