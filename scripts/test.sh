#!/usr/bin/env bash
# The test suite: set up .venv, lint, then the fast tier and the slow tier (pytest -m slow).
#   scripts/test.sh            both tiers (what CI runs)
#   scripts/test.sh --fast     the fast tier only
# Other arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
tiers=("not slow" "slow")
if [ "${1:-}" = "--fast" ]; then
  tiers=("not slow")
  shift
fi
.venv/bin/ruff check src tests
.venv/bin/ruff format --check src tests
for tier in "${tiers[@]}"; do
  start=$SECONDS
  echo "== tests: $tier"
  status=0
  .venv/bin/python -m pytest -q -m "$tier" "$@" || status=$?
  # exit 5: no test selected (e.g. a -k that matches nothing in this tier)
  if [ "$status" -ne 0 ] && [ "$status" -ne 5 ]; then
    exit "$status"
  fi
  echo "== tests: $tier took $((SECONDS - start)) s"
done
