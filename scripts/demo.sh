#!/usr/bin/env bash
# The main job: bootstrap if needed, then the closed loop in simulation from the paper's
# first case (tag at (150, 120) cm in the paper's frame = (1.2, -1.5) m in REP 103, the
# default planner, mode active). Prints a line per window and the outcome, records every topic to out/demo/bag (MCAP)
# and ends with run.png drawn from that bag and a paragraph on the run; also writes run.json.
# Extra arguments go to scripts/bringup.py (see scripts/bringup.py --help).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
exec python3 "$ROOT/scripts/bringup.py" --out "$ROOT/out/demo" --record "$@"
