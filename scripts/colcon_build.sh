#!/usr/bin/env bash
# Build this package with colcon, as on a ROS 2 Jazzy install, against the ROS 2 wheels of
# .venv, in the workspace build/colcon: a copy of the source tree in src/manip_design (without
# .venv, whose folders CMake refuses in the exported targets of a source folder, and without
# build output), then colcon's build/, install/ and log/:
#   scripts/colcon_build.sh
# The set-up builds the workspace once, from nothing. test/test_install_layout.py runs this
# again, so colcon rebuilds what the source has changed since, and checks what it installed.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${ROOT}/.venv"
WORKSPACE="${ROOT}/build/colcon"
JOBS="$(nproc)"

# As in scripts/setup_ros.sh: every Python colcon starts must set the wheels up anew.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

# A build folder made for another workspace cannot be reused: start anew.
cache="${WORKSPACE}/build/manip_design/CMakeCache.txt"
if [ -f "${cache}" ] \
    && ! grep -qxF "CMAKE_HOME_DIRECTORY:INTERNAL=${WORKSPACE}/src/manip_design" "${cache}"; then
  rm -rf "${WORKSPACE}"
fi
mkdir -p "${WORKSPACE}/src"
# The copy keeps the source's times, so colcon rebuilds only what has changed; made anew,
# it holds no file the source no longer has.
rm -rf "${WORKSPACE}/src/manip_design"
mkdir "${WORKSPACE}/src/manip_design"
tar -C "${ROOT}" --exclude=.venv --exclude=build --exclude=install --exclude=log \
  --exclude=.git --exclude=__pycache__ --exclude='*.egg-info' --exclude=results \
  --exclude=.pytest_cache --exclude=.mypy_cache --exclude=.hypothesis -cf - . \
  | tar -C "${WORKSPACE}/src/manip_design" -xpf -
generator=()
if command -v ninja > /dev/null; then
  generator=(-G Ninja)
fi
cd "${WORKSPACE}"
# colcon's own job limits, -j<cores> -l<cores>, hold ninja to one job at a time while the
# load average is above the core count (always so beside a parallel test run). A -j in
# MAKEFLAGS replaces them (colcon then adds none); cmake passes the level on.
AMENT_PREFIX_PATH="${VENV}" CMAKE_PREFIX_PATH="${VENV}" MAKEFLAGS="-j${JOBS}" \
  CMAKE_BUILD_PARALLEL_LEVEL="${JOBS}" \
  "${VENV}/bin/colcon" build --base-paths src --event-handlers console_direct+ \
  --cmake-args "${generator[@]}" -DPython3_EXECUTABLE="${VENV}/bin/python3" -DBUILD_TESTING=OFF
