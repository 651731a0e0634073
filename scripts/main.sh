#!/usr/bin/env bash
# The main job: set up .venv, then fly the corridor scenario; the run folder is runs/corridor.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/scripts/setup.sh"
cd "$root"
exec .venv/bin/flapnav fly corridor --seed 0 --out runs/corridor "$@"
