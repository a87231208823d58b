#!/usr/bin/env bash
# Create or reuse the virtual environment .venv at the repository root and install into it
# manip_design with its pinned dependencies, ROS 2 Jazzy and this package's interfaces.
# Safe to run again: it only does what is missing.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ROOT}/.venv"
PYTHON="${PYTHON:-python3}"

# Run a command with its output in .venv/<name>.log, shown only if the command fails.
logged() {
  local log="${VENV}/$1.log"
  shift
  if ! "$@" > "${log}" 2>&1; then
    cat "${log}" >&2
    echo "[setup] failed: $*" >&2
    exit 1
  fi
}

if [ ! -x "${VENV}/bin/python" ]; then
  echo "[setup] creating ${VENV##*/}"
  "${PYTHON}" -m venv "${VENV}"
fi

stamp="${VENV}/.manip_design_requirements"
wanted="$(cat "${ROOT}/requirements.txt" "${ROOT}/requirements-dev.txt" "${ROOT}/setup.py" \
  "${ROOT}/package.xml" | sha256sum | cut -d' ' -f1)"
if [ ! -f "${stamp}" ] || [ "$(cat "${stamp}")" != "${wanted}" ]; then
  echo "[setup] installing pinned requirements"
  logged pip-install "${VENV}/bin/python" -m pip install --disable-pip-version-check \
    -r "${ROOT}/requirements.txt" -r "${ROOT}/requirements-dev.txt"
  # The editable build warns about folders named like the package: that is the point here.
  logged editable-install "${VENV}/bin/python" -m pip install --disable-pip-version-check \
    --no-deps -e "${ROOT}"
  echo "${wanted}" > "${stamp}"
fi
# ROS 2 Jazzy from its PyPI wheels, and this package's interfaces built into the venv.
"${ROOT}/scripts/setup_ros.sh"
# The package built with colcon, as on a ROS 2 install, once: test/test_install_layout.py
# builds it again (colcon rebuilds what the source has changed) and checks it.
if [ ! -f "${ROOT}/build/colcon/install/manip_design/share/manip_design/package.xml" ]; then
  echo "[setup] building the package with colcon (build/colcon)"
  logged colcon-build "${ROOT}/scripts/colcon_build.sh"
fi
# Debian's Chromium for the browser tests of the view.
"${ROOT}/scripts/setup_browser.sh"
echo "[setup] ready: ${VENV##*/}"
