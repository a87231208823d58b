"""Benchmark of the ROS layer across processes: service round trips and the joint-state stream.

Prints a table and writes bench/results/ros.json:

1. Round trip (call to response, in this process) of SolveIGM and SolveIDM served by the
   model node in a process of its own, beside std_srvs/Trigger served by a tiny node in
   another process (started by this script, with the nodes' executor: the baseline), measured
   in the same run with the calls interleaved: median, p99 and their ratio to Trigger
   (target: within 1.5x). A second Trigger server on a MultiThreadedExecutor (as in the
   bring-up process, for the optimiser's action) shows what that executor costs.
2. The joint-state stream of the trajectory node at 100 Hz and 1 kHz, standalone (the node
   in a process of its own) and in the bring-up (manip-design bringup: the three nodes in
   one process and one MultiThreadedExecutor), idle and with an optimisation goal running
   beside the stream: achieved rate, the ticks the node skipped
   (from its /diagnostics), the samples missing here (each message is matched to the
   core's sample it carries), p99 jitter of the arrival intervals, and the speed of the
   motion against the wall clock (header stamps over arrival times: 1.0 when the motion
   plays in real time).

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; counts and durations are
fixed, so the benchmark ends by itself. Run: python bench/bench_ros.py [--calls N]
"""

import argparse
import json
import os
from pathlib import Path
import platform
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from manip_design.action import OptimiseDesign
from manip_design.model.params import load_params
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.ros.client import Kind, RosClient
from manip_design.ros.runtime import run_nodes
from manip_design.srv import SolveIDM, SolveIGM

# The node-process helpers the multi-process tests use (they are not part of the package).
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from ros_processes import (  # noqa: E402, I100
    LOCALHOST, node_environment, private_domain_id, start_node, stop_processes)

RESULTS = Path(__file__).resolve().parent / 'results' / 'ros.json'
DEFAULT_CALLS = 2000
WARMUP_CALLS = 100
START_DEADLINE_S = 20.0
CALL_DEADLINE_S = 5.0
STOP_DEADLINE_S = 10.0
TARGET_RATIO = 1.5
STREAM_RATES_HZ = (100.0, 1000.0)
STREAM_MODES = ('standalone', 'bring-up', 'bring-up+goal')
# The busy bring-up: a brute force over 41^4 designs runs while the stream is measured.
LONG_GOAL = OptimiseDesign.Goal(method='brute', n_min=[20], n_max=[20], step=[0.001])
STREAM_SECONDS = 4.0
STREAM_STATUS = 'manip_design/trajectory: stream'
# The first messages are left out: the stream settles after the subscription matched.
STREAM_SETTLE_S = 0.5
TRIGGER_NAMESPACE = 'manip_design_bench'
# The baseline server runs as the model node does (runtime.run_nodes: rclpy's
# SingleThreadedExecutor); a second one a MultiThreadedExecutor, as in the bring-up process
# with the optimiser, to show what that executor costs.
TRIGGER_EXECUTORS = ('nodes', 'multi')
# A workspace point and a moving configuration: the requests of the benchmark.
IGM_REQUEST = SolveIGM.Request(x=-0.5, y=0.4)
IDM_REQUEST = SolveIDM.Request(q=[1.0, 1.3], qd=[0.4, -0.2], qdd=[1.5, 0.5])


def trigger_service(executor):
    """Return the name of the baseline Trigger service run with `executor`."""
    return f'/{TRIGGER_NAMESPACE}/trigger_{executor}'


class TriggerServer(Node):
    """The baseline: a std_srvs/Trigger service that does nothing."""

    def __init__(self, executor, **kwargs):
        super().__init__(f'trigger_{executor}', namespace=TRIGGER_NAMESPACE, **kwargs)
        self.create_service(Trigger, trigger_service(executor), self._trigger)

    def _trigger(self, request, response):
        response.success = True
        return response


def serve_multi_threaded():
    """Serve the multi-threaded comparison until SIGTERM; return 0."""
    rclpy.init()
    node = TriggerServer('multi')
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def round_trips(client, calls):
    """Return the round-trip times (s) of each service, the calls interleaved."""
    services = {
        'std_srvs/Trigger (baseline)': (Trigger, trigger_service('nodes'), Trigger.Request()),
        'SolveIGM': (SolveIGM, 'solve_igm', IGM_REQUEST),
        'SolveIDM': (SolveIDM, 'solve_idm', IDM_REQUEST),
        'Trigger, multi-threaded': (Trigger, trigger_service('multi'), Trigger.Request()),
    }
    times = {label: [] for label in services}
    for index in range(WARMUP_CALLS + calls):
        for label, (service_type, name, request) in services.items():
            started = time.perf_counter()
            response = client.call(service_type, name, request, CALL_DEADLINE_S)
            elapsed = time.perf_counter() - started
            if getattr(response, 'code', 0) != 0:
                raise RuntimeError(f'{label}: {response.message}')
            if index >= WARMUP_CALLS:
                times[label].append(elapsed)
    return times


def service_rows(times):
    """Return the table rows of the round trips, with their ratios to the baseline."""
    stats = {label: (float(np.median(values)), float(np.percentile(values, 99)))
             for label, values in times.items()}
    base_median, base_p99 = next(iter(stats.values()))
    return [{'service': label, 'calls': len(times[label]), 'median_ms': median * 1e3,
             'p99_ms': p99 * 1e3, 'ratio_median': median / base_median,
             'ratio_p99': p99 / base_p99}
            for label, (median, p99) in stats.items()]


def stream(client, rate_hz, samples, mode):
    """Measure the joint-state stream of a trajectory node at `rate_hz`; return its row."""
    arrivals, stamps, positions, statuses = [], [], [], []

    def on_message(state):
        arrivals.append(time.perf_counter())
        stamps.append(state.header.stamp.sec + 1e-9 * state.header.stamp.nanosec)
        positions.append(state.position[:2])

    def on_diagnostics(array):
        statuses.extend((time.perf_counter(), {pair.key: pair.value for pair in status.values})
                        for status in array.status if status.name == STREAM_STATUS)

    settle, measured = (int(rate_hz * seconds) for seconds in (STREAM_SETTLE_S, STREAM_SECONDS))
    diagnostics = client.node.create_subscription(DiagnosticArray, '/diagnostics',
                                                  on_diagnostics, 10)
    try:
        client.echo('joint_states', on_message, settle + measured,
                    START_DEADLINE_S + STREAM_SETTLE_S + STREAM_SECONDS)
    finally:
        client.node.destroy_subscription(diagnostics)
    window_start = arrivals[settle]
    del arrivals[:settle], stamps[:settle], positions[:settle]
    sample_index = [int(np.argmin(np.linalg.norm(samples.q_active - q, axis=1)))
                    for q in np.array(positions)]
    steps = np.diff(sample_index) % len(samples.t_s)
    intervals = np.diff(arrivals)
    period = 1.0 / rate_hz
    # The node's own count of skipped ticks, between its first and last report in the window.
    reports = [(t, values) for t, values in statuses if t >= window_start]
    skipped = published = 0
    if len(reports) >= 2:
        (_, first), (_, last) = reports[0], reports[-1]
        skipped = int(last['ticks skipped in all']) - int(first['ticks skipped in all'])
        published = int(last['samples published']) - int(first['samples published'])
    return {
        'mode': mode, 'rate_hz': rate_hz, 'seconds': STREAM_SECONDS, 'received': len(arrivals),
        'achieved_hz': (len(arrivals) - 1) / (arrivals[-1] - arrivals[0]),
        'skipped_ticks': skipped, 'skipped_share': skipped / max(skipped + published, 1),
        'missing_samples': int(np.sum(steps - 1)),
        'jitter_std_ms': float(np.std(intervals)) * 1e3,
        'jitter_p99_ms': float(np.percentile(np.abs(intervals - period), 99)) * 1e3,
        'max_interval_ms': float(np.max(intervals)) * 1e3,
        'motion_speed': (stamps[-1] - stamps[0]) / (arrivals[-1] - arrivals[0]),
    }


def trajectory_samples(rate_hz):
    """Return the core's samples of the demo trajectory at `rate_hz`, nominal design."""
    return sample_trajectory(load_trajectory_config().plan(), load_params(), rate_hz)


def format_table(service_table, stream_table):
    """Return both tables as text."""
    lines = ['Service round trip across processes (this process -> the server, median '
             'and p99, ms)',
             f'  {"service":<30}{"calls":>7}{"median":>9}{"p99":>9}{"x median":>10}'
             f'{"x p99":>8}']
    for row in service_table:
        lines.append(f'  {row["service"]:<30}{row["calls"]:>7}{row["median_ms"]:>9.3f}'
                     f'{row["p99_ms"]:>9.3f}{row["ratio_median"]:>10.2f}'
                     f'{row["ratio_p99"]:>8.2f}')
    lines += ['', f'JointState stream of the trajectory node ({STREAM_SECONDS:g} s each)',
              f'  {"mode":<15}{"rate (Hz)":>10}{"achieved":>10}{"skipped":>9}{"missing":>9}'
              f'{"p99 |dt-T| (ms)":>17}{"max dt (ms)":>13}{"speed":>8}']
    for row in stream_table:
        lines.append(f'  {row["mode"]:<15}{row["rate_hz"]:>10g}{row["achieved_hz"]:>10.1f}'
                     f'{row["skipped_ticks"]:>9}{row["missing_samples"]:>9}'
                     f'{row["jitter_p99_ms"]:>17.3f}{row["max_interval_ms"]:>13.2f}'
                     f'{row["motion_speed"]:>8.3f}')
    lines.append('  skipped: ticks the node skipped (its /diagnostics); missing: samples not '
                 'received here; speed: stamps over arrival times (1: real time)')
    return '\n'.join(lines)


def start_stream(mode, rate_hz, logs):
    """Start a trajectory node at `rate_hz` alone, or the whole bring-up; return the Popen."""
    if mode == 'standalone':
        return start_node('trajectory', {'rate_hz': rate_hz}, stdout=logs,
                          stderr=subprocess.STDOUT)
    command = [sys.executable, str(Path(sys.executable).parent / 'manip-design'), 'bringup',
               '--ros-args', '-p', f'rate_hz:={rate_hz}']
    return subprocess.Popen(command, env=node_environment(LOCALHOST), stdout=logs,
                            stderr=subprocess.STDOUT)


def measure_services(client, calls, logs):
    """Start the servers, measure the round trips, stop them; return (rows, exit codes)."""
    processes = []
    try:
        processes.append(start_node('model', stdout=logs, stderr=subprocess.STDOUT))
        processes += [subprocess.Popen(
            [sys.executable, __file__, '--trigger-server', executor],
            env=node_environment(LOCALHOST), stdout=logs, stderr=subprocess.STDOUT)
            for executor in TRIGGER_EXECUTORS]
        for name in ['solve_idm'] + [trigger_service(e) for e in TRIGGER_EXECUTORS]:
            client.find(name, [Kind.SERVICE], START_DEADLINE_S)
        rows = service_rows(round_trips(client, calls))
        print('  measured the services', file=sys.stderr)
        return rows, stop_processes(processes, STOP_DEADLINE_S)
    finally:
        stop_processes(processes, STOP_DEADLINE_S)


def measure_streams(client, logs):
    """Measure the stream in every mode at every rate; return (rows, exit codes)."""
    rows, codes = [], []
    for mode in STREAM_MODES:
        for rate_hz in STREAM_RATES_HZ:
            processes = [start_stream(mode, rate_hz, logs)]
            try:
                goal = None
                if mode.endswith('+goal'):
                    goal = client.send_goal(OptimiseDesign, 'optimise_design', LONG_GOAL,
                                            timeout_s=START_DEADLINE_S)
                rows.append(stream(client, rate_hz, trajectory_samples(rate_hz), mode))
                if goal is not None:
                    client.cancel_goal(goal, CALL_DEADLINE_S)
                print(f'  measured the stream at {rate_hz:g} Hz, {mode}', file=sys.stderr)
            finally:
                codes += stop_processes(processes, STOP_DEADLINE_S)
    return rows, codes


def main():
    """Run the benchmark, print the table and write the JSON results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--calls', type=int, default=DEFAULT_CALLS,
                        help=f'measured calls per service (default {DEFAULT_CALLS})')
    parser.add_argument('--streams-only', action='store_true',
                        help='measure the stream only, not the service round trips')
    parser.add_argument('--trigger-server', choices=TRIGGER_EXECUTORS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.trigger_server == 'nodes':
        return run_nodes([lambda: TriggerServer('nodes')])
    if args.trigger_server == 'multi':
        return serve_multi_threaded()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = LOCALHOST
    # Other nodes of the machine cannot answer for the benchmark's in a domain of its own.
    os.environ['ROS_DOMAIN_ID'] = str(private_domain_id())
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    log_path = RESULTS.with_suffix('.log')
    started = time.perf_counter()
    with open(log_path, 'wb') as logs:
        with RosClient() as client:
            services, codes = ([], []) if args.streams_only else measure_services(
                client, args.calls, logs)
            streams, stream_codes = measure_streams(client, logs)
            codes += stream_codes
    within = all(row['ratio_median'] <= TARGET_RATIO for row in services
                 if row['service'].startswith('Solve'))
    print(format_table(services, streams))
    if services:
        print(f'\nTarget: SolveIGM and SolveIDM within {TARGET_RATIO:g}x of Trigger (median): '
              f'{"met" if within else "MISSED"}')
    print(f'Server processes ended with codes {codes} (0: a clean stop on SIGTERM)')
    total_s = time.perf_counter() - started
    print(f'Total benchmark time: {total_s:.1f} s')
    RESULTS.write_text(json.dumps({
        'machine': {'python': platform.python_version(), 'processor': platform.machine(),
                    'cpus': os.cpu_count(), 'rclpy_executor': 'MultiThreadedExecutor'},
        'services': services, 'streams': streams, 'target_ratio': TARGET_RATIO,
        'within_target': within, 'exit_codes': codes, 'total_seconds': total_s,
    }, indent=2) + '\n', encoding='utf-8')
    root = Path(__file__).resolve().parents[1]
    print(f'Wrote {RESULTS.relative_to(root)} (server logs: {log_path.relative_to(root)})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
