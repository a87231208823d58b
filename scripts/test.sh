#!/usr/bin/env bash
# Set everything up, then run the linters, the type checker and the whole test suite.
#   scripts/test.sh [--fast] [pytest arguments...]
# --fast skips the tests marked slow (the multi-process and figure tests): the inner loop.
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
.venv/bin/python -m mypy --follow-imports=silent --ignore-missing-imports \
  manip_design/ros/{codes,conversions,health,names,parameters}.py manip_design/view/follow.py
echo "[test] pytest"
.venv/bin/python -m pytest -q "${PYTEST_ARGS[@]}" "$@"
