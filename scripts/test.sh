#!/usr/bin/env bash
# Set everything up, then run the linters, the type checker and the whole test suite.
#   scripts/test.sh [--fast] [pytest arguments...]
# --fast skips the tests marked slow (the multi-process and figure tests): the inner loop.
# The tests run on TEST_WORKERS processes (pytest-xdist; default 3, 0: in this process),
# each test file in one of them (its module fixtures set up once), each worker's ROS
# processes in a ROS domain of its own (test/ros_processes.private_domain_id).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
FAST=0
if [ "${1:-}" = "--fast" ]; then
  shift
  FAST=1
fi
"${ROOT}/scripts/setup.sh"
cd "${ROOT}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=OFF
# Bytecode caches (__pycache__, ignored by git): without them each pytest worker rewrites and
# compiles every test module again, and each process a test starts compiles the package.
unset PYTHONDONTWRITEBYTECODE

lint() {
  # Each file of the two per-file linters once, until it or their settings change
  # (scripts/lint_cached.py): flake8 takes 17 s of CPU over the whole tree.
  echo "[test] flake8"
  .venv/bin/python scripts/lint_cached.py flake8 manip_design test bench scripts setup.py
  echo "[test] pydocstyle"
  .venv/bin/python scripts/lint_cached.py pydocstyle manip_design
  echo "[test] mypy (the core; settings in setup.cfg)"
  .venv/bin/python -m mypy
  echo "[test] mypy (the ROS layer's typed modules; rclpy ships no type information)"
  # A cache of its own: with the core's options in the same cache, each run of one would
  # invalidate the other's and check everything again (20 s or more).
  .venv/bin/python -m mypy --follow-imports=silent --ignore-missing-imports \
    --cache-dir .mypy_cache/ros manip_design/ros/{codes,health,names,parameters}.py \
    manip_design/ros/conversions/*.py manip_design/view/follow.py
}

# The linters run beside pytest (which waits on processes and sockets much of its time);
# their output comes after pytest's first phase, and their failure fails the run.
LINT_LOG="$(mktemp)"
lint >"${LINT_LOG}" 2>&1 &
LINT_PID=$!
LINT_STATUS=
finish_lint() {
  if [ -z "${LINT_STATUS}" ]; then
    LINT_STATUS=0
    wait "${LINT_PID}" || LINT_STATUS=$?
    cat "${LINT_LOG}"
    rm -f "${LINT_LOG}"
    if [ "${LINT_STATUS}" -ne 0 ]; then
      echo "[test] the linters failed (exit ${LINT_STATUS})"
    fi
  fi
  return "${LINT_STATUS}"
}
# A failed pytest exits at once: the linters' output still comes.
trap 'finish_lint || true' EXIT

echo "[test] pytest"
# pytest's exit code 5 is "no test selected" (a file filter without any): not a failure.
run_pytest() {
  local status=0
  .venv/bin/python -m pytest -q "$@" || status=$?
  if [ "${status}" -ne 0 ] && [ "${status}" -ne 5 ]; then
    exit "${status}"
  fi
}
# One worker more than a 2-core machine's cores: the multi-process tests spend much of their
# time waiting on processes and sockets (measured: the whole suite 5 min 02 s on 2 workers,
# 4 min 25 s on 3).
WORKERS="${TEST_WORKERS:-3}"
if [ "${FAST}" = "1" ]; then
  # The tests marked serial are multi-process ones, all marked slow too.
  MARKS="not slow"
else
  MARKS="not serial"
fi
if [ "${WORKERS}" = "0" ]; then
  if [ "${FAST}" = "1" ]; then
    run_pytest -m "${MARKS}" "$@"
  else
    run_pytest "$@"
  fi
  finish_lint || exit 1
  exit 0
fi
run_pytest -n "${WORKERS}" --dist loadfile -m "${MARKS}" "$@"
finish_lint || exit 1
if [ "${FAST}" = "0" ]; then
  # The timing-sensitive tests, after the others and alone.
  echo "[test] pytest: the tests marked serial, alone"
  run_pytest -m serial "$@"
fi
