"""Speed of what shows the arm: the URDF, a design switch's messages, the markers, the GIF.

Run it with the project's interpreter from the repository root:

    python bench/bench_visualisation.py

It prints a table and writes bench/results/visualisation.json. Times are medians over
repeats (time.perf_counter) of one call each, beside the period of the 100 Hz joint-state
stream, which the work of a design switch must not hold up (it runs in the trajectory
node's executor, not in the stream's thread). No ROS context is needed: the messages are
built, not sent.
"""

from dataclasses import asdict, dataclass
import json
from pathlib import Path
import platform
import statistics
import sys
import tempfile
import time

from builtin_interfaces.msg import Time
from rclpy.serialization import serialize_message

from manip_design.criteria.criterion import evaluate_design
from manip_design.model.params import Design, load_params
from manip_design.model.urdf import load_actuator_limits, robot_description
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.report.animation import arm_animation, FRAME_COUNT
from manip_design.report.scene import arm_scene
from manip_design.ros import conversions

REPEATS = 7
ANIMATION_REPEATS = 3
STREAM_PERIOD_S = 0.01
OPTIMUM = Design(0.62, 0.46, 0.28, 0.15, -0.1)
REPOSITORY_ROOT = Path(__file__).resolve().parents[1]
RESULTS_PATH = REPOSITORY_ROOT / 'bench' / 'results' / 'visualisation.json'


@dataclass(frozen=True)
class Measurement:
    """One timed operation: its name and the median wall time of one call (s)."""

    name: str
    seconds_per_call: float

    @property
    def stream_periods(self):
        """The time in periods of the 100 Hz stream."""
        return self.seconds_per_call / STREAM_PERIOD_S


def median_seconds(function, repeats=REPEATS):
    """Return the median wall time of function() over `repeats` calls (s)."""
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def measurements():
    """Time every operation; return the Measurements."""
    params = load_params()
    config = load_trajectory_config()
    samples = sample_trajectory(config.plan(), params, config.rate_hz)
    actuators = load_actuator_limits()
    evaluation = evaluate_design(params.design, params.mass, params.criterion)
    scene = arm_scene(params, samples, len(samples.t_s) // 2, evaluation, config.points)

    def switch():
        text = robot_description(params.design, params.mass, params.criterion, actuators)
        evaluate_design(params.design, params.mass, params.criterion)
        serialize_message(conversions.robot_description_msg(text))
        serialize_message(conversions.joint_trajectory(samples))
        serialize_message(conversions.marker_array(scene, Time()))

    optimum = sample_trajectory(config.plan(), params.with_design(OPTIMUM), config.rate_hz)
    runs = [('nominal', params.design, samples), ('grid optimum', OPTIMUM, optimum)]
    with tempfile.TemporaryDirectory() as folder:
        gif = Path(folder) / 'arm.gif'

        def animate():
            arm_animation(runs, params.criterion.workspace, config.points, gif, 'the arm')

        animation_seconds = median_seconds(animate, ANIMATION_REPEATS)
    return [
        Measurement('URDF of one design', median_seconds(
            lambda: robot_description(params.design, params.mass, params.criterion,
                                      actuators))),
        Measurement(f'JointTrajectory of the demo ({len(samples.t_s)} points), serialized',
                    median_seconds(lambda: serialize_message(
                        conversions.joint_trajectory(samples)))),
        Measurement('MarkerArray of one scene, serialized', median_seconds(
            lambda: serialize_message(conversions.marker_array(scene, Time())))),
        Measurement('a design switch: URDF, criterion, three messages', median_seconds(switch)),
        Measurement(f'animation, {FRAME_COUNT} frames of two designs', animation_seconds),
    ]


def table(rows):
    """Return the measurements as text."""
    width = max(len(row.name) for row in rows)
    lines = [f'{"operation":<{width}}  {"ms per call":>12}  {"100 Hz periods":>14}']
    lines += [f'{row.name:<{width}}  {1e3 * row.seconds_per_call:12.2f}  '
              f'{row.stream_periods:14.2f}' for row in rows]
    return '\n'.join(lines)


def main():
    """Run the benchmark, print the table, write the JSON results."""
    rows = measurements()
    print(table(rows))
    results = {
        'environment': {'python': sys.version.split()[0], 'machine': platform.machine(),
                        'processor': platform.processor()},
        'stream_period_s': STREAM_PERIOD_S,
        'measurements': [dict(asdict(row), stream_periods=row.stream_periods) for row in rows],
    }
    RESULTS_PATH.parent.mkdir(parents=True, exist_ok=True)
    RESULTS_PATH.write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    print(f'wrote {RESULTS_PATH.relative_to(REPOSITORY_ROOT)}')


if __name__ == '__main__':
    main()
