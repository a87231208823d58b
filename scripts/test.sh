#!/usr/bin/env bash
# Set everything up, then run the linters and the whole test suite.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"${ROOT}/scripts/setup.sh"
cd "${ROOT}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=OFF
echo "[test] flake8"
.venv/bin/python -m flake8 manip_design test bench setup.py
echo "[test] pydocstyle"
.venv/bin/python -m pydocstyle manip_design
echo "[test] pytest"
.venv/bin/python -m pytest -q "$@"
