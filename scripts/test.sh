#!/usr/bin/env bash
# Every test: bootstrap if needed, lint, then the unit tests of each package and the
# integration tests of test/ (rclpy executors in-process, and nodes as separate processes),
# with line coverage. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
# Each run gets its own DDS domain, so parallel runs on one machine never see each other: a
# domain is taken by holding a lock on it for the whole run (two runs that picked one number
# at random would collide now and then, and break each other's closed loops).
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
  for id in $(shuf -i 1-100); do
    exec {domain_lock}>"${TMPDIR:-/tmp}/rfid-ros-domain-$id.lock"
    if flock -n "$domain_lock"; then
      export ROS_DOMAIN_ID=$id
      break
    fi
    exec {domain_lock}>&-
  done
  [ -n "${ROS_DOMAIN_ID:-}" ] || { echo "[test] every DDS domain 1..100 is taken" >&2; exit 1; }
fi
echo "[test] ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE"
echo "[test] ruff"
ruff check .
# Line coverage of the packages as installed (the copies the tests import), reported
# against the sources (see [tool.coverage.paths] in pyproject.toml).
cov=()
for pkg in rfid_core rfid_ros rfid_reader_driver rfid_localizer rfid_mpc_planner rfid_motion wmr_sim rfid_sim rfid_eval rfid_bringup; do
  for dir in "$ROOT"/install/"$pkg"/lib/python3*/site-packages/"$pkg"; do
    [ -d "$dir" ] && cov+=("--cov=$dir")
  done
done
rm -f "$ROOT"/.coverage "$ROOT"/.coverage.*
# In parallel where pytest-xdist is installed (requirements/test.txt): RFID_TEST_WORKERS
# processes (by default two where the machine has two cores or more; 0: one process), each
# taking tests as it frees up, in a DDS domain of its own (see conftest.py, docs/testing.md).
if [ -n "${RFID_TEST_WORKERS:-}" ]; then
  workers="$RFID_TEST_WORKERS"
elif [ "$(nproc 2>/dev/null || echo 1)" -ge 2 ]; then
  workers=2
else
  workers=0
fi
par=()
if [ "$workers" != 0 ] && python3 -c 'import xdist' 2>/dev/null; then
  par=(-n "$workers" --dist worksteal)
fi
echo "[test] pytest ${par[*]:-(one process)}"
# The slowest tests are listed at the end: where the suite's time goes.
pytest "${cov[@]}" "${par[@]}" --cov-report=term:skip-covered --durations=20 "$@"
# The floor holds for the ROS-free modules (the algorithms); node wrappers are exercised by
# the integration tests, partly in other processes that coverage does not follow.
echo "[test] line coverage of the ROS-free modules (floor 90 %)"
coverage report --fail-under=90 --omit='*_node.py,*/approach_monitor.py,*/rfid_ros/*,*/setup.py,*/test/*'
