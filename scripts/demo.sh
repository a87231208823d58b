#!/usr/bin/env bash
# Set everything up, then run the main job over ROS 2: bring the three nodes up, call the IGM
# and IDM services, optimise the design through the action (printing its progress), stream the
# trajectory with its torques for the nominal and then the optimised design, and print the
# recomputed Table 3; record one cycle of every topic into a ROS 2 bag (MCAP) and print its
# summary. Every process started here is stopped before the script ends.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"${ROOT}/scripts/setup.sh"

VENV="${ROOT}/.venv"
PY="${VENV}/bin/python"
MD="${VENV}/bin/manip-design"
LOG_DIR="${ROOT}/build/demo"
BRINGUP_LOG="${LOG_DIR}/bringup.log"
# Discovery over loopback only. A domain of the demo's own, so that other ROS 2 nodes on this
# machine cannot answer for ours; set ROS_DOMAIN_ID to watch the demo with ros2 tools.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(($$ % 101 + 1))}"
# The ROS wheels' start-up marker must not reach the processes started here (see setup_ros.sh).
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
STOP_DEADLINE_S=10
START_DEADLINE_S=30
# A whole cycle's worth of joint states, with time to spare for discovery and load.
CYCLE_TIMEOUT_S=20

BRINGUP_PID=''
stop_bringup() {
  local status=$?
  if [ -n "${BRINGUP_PID}" ] && kill -0 "${BRINGUP_PID}" 2> /dev/null; then
    kill -TERM "${BRINGUP_PID}"
    local waited=0
    while kill -0 "${BRINGUP_PID}" 2> /dev/null && [ "${waited}" -lt $((STOP_DEADLINE_S * 10)) ]; do
      sleep 0.1
      waited=$((waited + 1))
    done
    if kill -0 "${BRINGUP_PID}" 2> /dev/null; then
      echo "[demo] the nodes did not stop within ${STOP_DEADLINE_S} s: killed" >&2
      kill -KILL "${BRINGUP_PID}"
    fi
    local code=0
    wait "${BRINGUP_PID}" || code=$?
    echo "[demo] nodes stopped (exit code ${code}); their log: ${BRINGUP_LOG#"${ROOT}"/}"
  fi
  exit "${status}"
}
trap stop_bringup EXIT

section() {
  printf '\n== %s\n' "$*"
}

# Reads JointState messages as JSON lines; prints their count and the peak actuator torques.
peak_torques() {
  "${PY}" -c '
import json, sys
efforts = [json.loads(line)["effort"][:2] for line in sys.stdin]
peaks = [max(abs(effort[k]) for effort in efforts) for k in (0, 1)]
print(f"  {len(efforts)} joint states: peak |tau1| {peaks[0]:.1f} N m, "
      f"peak |tau2| {peaks[1]:.1f} N m")'
}

json_field() {
  "${PY}" -c 'import json, sys; print(json.dumps(json.loads(sys.stdin.readline())[sys.argv[1]]))' "$1"
}

# The samples of one cycle of the demo path at the stream's rate (the same for every design:
# the path and its speed profile do not depend on it).
CYCLE_SAMPLES="$("${MD}" trajectory --json | "${PY}" -c \
  'import json, sys; print(len(json.load(sys.stdin)["samples"]))')"
CYCLE_S="$("${MD}" trajectory --json | "${PY}" -c \
  'import json, sys; print(json.load(sys.stdin)["duration"])')"

section "Bring-up: model, optimiser and trajectory nodes in one process (ROS domain ${ROS_DOMAIN_ID})"
mkdir -p "${LOG_DIR}"
# Feedback at 100 Hz: the report's problem takes well under a second here.
"${MD}" bringup --ros-args -p feedback_rate_hz:=100.0 > "${BRINGUP_LOG}" 2>&1 &
BRINGUP_PID=$!
echo "  manip-design bringup running, log in ${BRINGUP_LOG#"${ROOT}"/}"

section 'IGM: the joints that put the end effector at X = (-0.5, 0.4) m'
echo '$ manip-design call solve_igm "{x: -0.5, y: 0.4}"'
"${MD}" call solve_igm '{x: -0.5, y: 0.4}' --wait "${START_DEADLINE_S}"
q="$("${MD}" call solve_igm '{x: -0.5, y: 0.4}' --json | json_field q)"

section 'IDM: the actuator torques there, moving'
request="{q: ${q}, qd: [0.5, -0.3], qdd: [1.0, 0.5]}"
echo "\$ manip-design call solve_idm \"${request}\""
"${MD}" call solve_idm "${request}"

section 'The trajectory stream, nominal design: three joint states, then one whole cycle'
echo '$ manip-design echo joint_states --count 3'
"${MD}" echo joint_states --count 3
"${MD}" echo joint_states --count "${CYCLE_SAMPLES}" --timeout "${CYCLE_TIMEOUT_S}" --json \
  | peak_torques

section 'A ROS 2 bag of one cycle: the topics of the suite recorded into an MCAP file'
BAG="${LOG_DIR}/one_cycle.mcap"
rm -f "${BAG}"
echo "\$ manip-design record --out ${BAG#"${ROOT}"/} --duration ${CYCLE_S}"
"${MD}" record --out "${BAG}" --duration "${CYCLE_S}"

section "Optimisation through the action: the report's problem (culling, then the local method)"
echo '$ manip-design call optimise_design "{}" --feedback'
"${MD}" call optimise_design '{}' --feedback

section 'The latched result: the trajectory node follows it; restart its cycle with that design'
echo '$ manip-design echo optimised_design --count 1 --json'
design="$("${MD}" echo optimised_design --count 1 --json | json_field design)"
echo "  design ${design}"
l1="$(echo "${design}" | "${PY}" -c 'import json, sys; print(json.load(sys.stdin)["l1"])')"
for _ in $(seq 50); do
  streamed="$("${MD}" call trajectory/get_parameters '{names: [design.l1]}' --json \
    | json_field values | "${PY}" -c 'import json, sys; print(json.load(sys.stdin)[0]["double_value"])')"
  [ "${streamed}" = "${l1}" ] && break
  sleep 0.1
done
echo "  trajectory node design.l1 = ${streamed} m (the optimised design's: ${l1} m)"
"${MD}" call restart_trajectory

section 'The trajectory stream, optimised design: three joint states, then one whole cycle'
"${MD}" echo joint_states --count 3
"${MD}" echo joint_states --count "${CYCLE_SAMPLES}" --timeout "${CYCLE_TIMEOUT_S}" --json \
  | peak_torques

section "Table 3 of the report, recomputed"
"${MD}" table
