#!/usr/bin/env bash
# Set everything up, then run the linters, the type checker and the whole test suite.
#   scripts/test.sh [--fast] [pytest arguments...]
# --fast skips the tests marked slow (the multi-process and figure tests): the inner loop.
# The tests run on TEST_WORKERS processes (pytest-xdist; default 2, 0: in this process),
# each test file in one of them (its module fixtures set up once), each worker's ROS
# processes in a ROS domain of its own (test/ros_processes.private_domain_id).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTEST_ARGS=()
if [ "${1:-}" = "--fast" ]; then
  shift
  PYTEST_ARGS=(-m "not slow")
fi
"${ROOT}/scripts/setup.sh"
cd "${ROOT}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=OFF
echo "[test] flake8"
.venv/bin/python -m flake8 manip_design test bench scripts setup.py
echo "[test] pydocstyle"
.venv/bin/python -m pydocstyle manip_design
echo "[test] mypy (the core; settings in setup.cfg)"
.venv/bin/python -m mypy
echo "[test] mypy (the ROS layer's typed modules; rclpy ships no type information)"
# A cache of its own: with the core's options in the same cache, each run of one would
# invalidate the other's and check everything again (20 s or more).
.venv/bin/python -m mypy --follow-imports=silent --ignore-missing-imports \
  --cache-dir .mypy_cache/ros manip_design/ros/{codes,conversions,health,names,parameters}.py
echo "[test] pytest"
WORKERS="${TEST_WORKERS:-2}"
if [ "${WORKERS}" != "0" ]; then
  PYTEST_ARGS+=(-n "${WORKERS}" --dist loadfile)
fi
.venv/bin/python -m pytest -q "${PYTEST_ARGS[@]}" "$@"
