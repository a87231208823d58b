#!/usr/bin/env bash
# Set everything up, then run the main job: the model's summary for the nominal design.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"${ROOT}/scripts/setup.sh"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
"${ROOT}/.venv/bin/manip-design" summary "$@"
