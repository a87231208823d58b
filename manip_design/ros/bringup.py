"""Bringing the nodes up: all three in one process, or each node as a child process.

`run` (`manip-design bringup`) runs the model, optimiser and trajectory nodes in one process
and one MultiThreadedExecutor, until Ctrl-C or SIGTERM. On a full ROS 2 install the launch
file launch/manip_design.launch.py starts the same nodes as three processes.

`start_node` and `stop_processes` start a node's console script as a child process and end
it, for tests, benchmarks and scripts. A child gets the environment ROS needs here: a
discovery range (loopback only, by default) and none of the marker by which the ROS wheels'
start-up of a parent would make the child skip its own.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from .model_node import ModelNode
from .optimiser_node import OptimiserNode
from .runtime import DISCOVERY_VARIABLE, LOCALHOST, run_nodes
from .trajectory_node import TrajectoryNode

PACKAGE = 'manip_design'
NODES = (ModelNode, OptimiserNode, TrajectoryNode)
# The console scripts of setup.py, one per node (the launch file starts the same ones).
NODE_SCRIPTS = {
    'model': 'manip-design-model-node',
    'optimiser': 'manip-design-optimiser-node',
    'trajectory': 'manip-design-trajectory-node',
}
DOMAIN_VARIABLE = 'ROS_DOMAIN_ID'
# Domain IDs 1 to 101 stay clear of the default domain 0 and of the ports of Linux's
# ephemeral range.
PRIVATE_DOMAINS = range(1, 102)
# The ROS wheels' start-up re-executes Python with the library path set, marking that in
# this variable; a child that inherits it skips the set-up and cannot load librcl.
BOOTSTRAP_MARKER = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
PROGRAM = 'manip-design bringup'


def run(params_file=None, ros_args=()):
    """Run the three nodes in this process until Ctrl-C or SIGTERM; return the exit code.

    Parameters
    ----------
    params_file : str, optional
        ROS parameter file for the nodes (config/nodes.yaml is an example).
    ros_args : sequence of str
        More ROS arguments (what follows --ros-args).

    Returns
    -------
    int
        0 after a requested shutdown, 2 if a node refused its parameters.
    """
    return run_nodes(NODES, ros_arguments(params_file, ros_args))


def ros_arguments(params_file=None, ros_args=()):
    """Return the argument list for rclpy.init: the program name, then the ROS arguments.

    The file comes first, so that a -p of `ros_args` overrides its /** entries.
    """
    extra = (['--params-file', str(params_file)] if params_file else []) + list(ros_args)
    return [PROGRAM] + (['--ros-args'] + extra if extra else [])


def private_domain_id():
    """Return a ROS domain ID of this process's own (from its pid), 1 to 101.

    Nodes started in it by tests and benchmarks cannot be answered by other nodes of the
    machine, which stay in their domains.
    """
    return PRIVATE_DOMAINS[os.getpid() % len(PRIVATE_DOMAINS)]


def node_environment(discovery=LOCALHOST, environ=None):
    """Return the environment of a child ROS process.

    Parameters
    ----------
    discovery : str
        ROS_AUTOMATIC_DISCOVERY_RANGE: 'LOCALHOST' or 'OFF'.
    environ : mapping, optional
        The environment to start from; default: this process's.
    """
    env = dict(os.environ if environ is None else environ)
    env.pop(BOOTSTRAP_MARKER, None)
    env[DISCOVERY_VARIABLE] = discovery
    # Log lines reach a pipe as they are written, not when a buffer fills.
    env['PYTHONUNBUFFERED'] = '1'
    return env


def node_executable(node):
    """Return the path of a node's console script.

    Looks beside this interpreter (a virtual environment), then in lib/manip_design of the
    AMENT_PREFIX_PATH prefixes (a colcon install).

    Raises
    ------
    FileNotFoundError
        If no candidate exists.
    """
    script = NODE_SCRIPTS[node]
    prefixes = [entry for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                if entry]
    candidates = [Path(sys.executable).parent / script]
    candidates += [Path(prefix) / 'lib' / PACKAGE / script for prefix in prefixes]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f'{script} not found in ' + ', '.join(map(str, candidates)))


def start_node(node, parameters=None, params_file=None, discovery=LOCALHOST, **popen_kwargs):
    """Start one node as a child process running this interpreter; return the Popen.

    Parameters
    ----------
    node : str
        'model', 'optimiser' or 'trajectory'.
    parameters : dict, optional
        Parameter name -> value, passed as -p name:=value (they override `params_file`).
    params_file : str or Path, optional
        ROS parameter file.
    discovery : str
        The child's ROS_AUTOMATIC_DISCOVERY_RANGE.
    **popen_kwargs
        For subprocess.Popen (stdout, stderr, ...).
    """
    ros_args = ['--params-file', str(params_file)] if params_file else []
    for name, value in (parameters or {}).items():
        ros_args += ['-p', f'{name}:={_parameter_text(value)}']
    command = [sys.executable, str(node_executable(node))]
    command += ['--ros-args'] + ros_args if ros_args else []
    return subprocess.Popen(command, env=node_environment(discovery), **popen_kwargs)


def _parameter_text(value):
    # rclpy reads -p values as YAML.
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def stop_processes(processes, timeout_s):
    """Send SIGTERM to every process, wait up to `timeout_s` in all, then kill what is left.

    Returns
    -------
    list of int or None
        Each process's exit code, None for one that had to be killed.
    """
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + timeout_s
    codes = []
    for process in processes:
        try:
            codes.append(process.wait(timeout=max(deadline - time.monotonic(), 0.0)))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
            codes.append(None)
    return codes
