"""Node processes for the multi-process tests and the benchmarks (not part of the package).

A child gets the environment ROS needs here: discovery over loopback only (or none), and
none of the marker by which the ROS wheels' start-up of a parent would make the child skip
its own. Nodes are started from their installed executables in lib/manip_design, with the
command line launch_ros builds for the launch file's nodes:

    EXE --ros-args -r __ns:=/NS --params-file FILE ... -p NAME:=VALUE ...
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

PACKAGE = 'manip_design'
DEFAULT_NAMESPACE = '/manip_design'
# The node executables the launch file starts, installed in <prefix>/lib/manip_design.
NODE_EXECUTABLES = {
    'model': 'manip-design-model-node',
    'optimiser': 'manip-design-optimiser-node',
    'trajectory': 'manip-design-trajectory-node',
}
DISCOVERY_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
LOCALHOST = 'LOCALHOST'
DOMAIN_VARIABLE = 'ROS_DOMAIN_ID'
# How long a node process looks for nodes of its names before starting (runtime.py): in a
# private domain only a test that starts two suites on purpose needs the full wait.
DUPLICATE_WAIT_VARIABLE = 'MANIP_DESIGN_DUPLICATE_WAIT_S'
QUICK_DUPLICATE_WAIT_S = 0.2
# Domain IDs 1 to 101 stay clear of the default domain 0 and of the ports of Linux's
# ephemeral range.
PRIVATE_DOMAINS = range(1, 102)
TEST_DOMAIN_VARIABLE = 'MANIP_DESIGN_TEST_DOMAIN_ID'
# The ROS wheels' start-up re-executes Python with the library path set, marking that in
# this variable; a child that inherits it skips the set-up and cannot load librcl.
BOOTSTRAP_MARKER = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
# Runs the manip-design command line with this interpreter.
CLI = [sys.executable, '-c', 'import sys; from manip_design.cli import main; sys.exit(main())']


def private_domain_id():
    """Return a ROS domain ID of this process's own, 1 to 101.

    Nodes started in it cannot be answered by other nodes of the machine, which stay in
    their domains. From the pid; in a pytest-xdist worker, from the run's id and the
    worker's number, so that the workers of one run (gw0, gw1, ...) never share a domain.
    The environment variable MANIP_DESIGN_TEST_DOMAIN_ID chooses the first domain instead
    (a machine whose users each have a domain of their own); workers count on from it.
    """
    worker = os.environ.get('PYTEST_XDIST_WORKER', '')
    offset = int(worker[2:]) if worker.startswith('gw') and worker[2:].isdigit() else 0
    chosen = os.environ.get(TEST_DOMAIN_VARIABLE)
    if chosen:
        return PRIVATE_DOMAINS[(int(chosen) - PRIVATE_DOMAINS.start + offset)
                               % len(PRIVATE_DOMAINS)]
    run = os.environ.get('PYTEST_XDIST_TESTRUNUID', '')
    if worker and run:
        first = int.from_bytes(run.encode(), 'big') % len(PRIVATE_DOMAINS)
        return PRIVATE_DOMAINS[(first + offset) % len(PRIVATE_DOMAINS)]
    return PRIVATE_DOMAINS[os.getpid() % len(PRIVATE_DOMAINS)]


def node_environment(discovery=LOCALHOST, environ=None, duplicate_wait_s=None):
    """Return the environment of a child ROS process.

    Parameters
    ----------
    discovery : str
        ROS_AUTOMATIC_DISCOVERY_RANGE: 'LOCALHOST' or 'OFF'.
    environ : mapping, optional
        The environment to start from; default: this process's.
    duplicate_wait_s : float, optional
        How long the child's start-up looks for nodes of its names; default: the short
        QUICK_DUPLICATE_WAIT_S unless `environ` says otherwise.
    """
    env = dict(os.environ if environ is None else environ)
    env.pop(BOOTSTRAP_MARKER, None)
    env[DISCOVERY_VARIABLE] = discovery
    if duplicate_wait_s is not None:
        env[DUPLICATE_WAIT_VARIABLE] = str(duplicate_wait_s)
    else:
        env.setdefault(DUPLICATE_WAIT_VARIABLE, str(QUICK_DUPLICATE_WAIT_S))
    # Log lines reach a pipe as they are written, not when a buffer fills.
    env['PYTHONUNBUFFERED'] = '1'
    # A crash in the middleware's C code leaves the Python stacks of every thread in the log.
    env['PYTHONFAULTHANDLER'] = '1'
    return env


def package_libexec(prefix=None):
    """Return <prefix>/lib/manip_design, where ros2 run and launch_ros look for executables.

    Default prefix: this interpreter's (the virtual environment).
    """
    return Path(sys.prefix if prefix is None else prefix) / 'lib' / PACKAGE


def node_executable(node, prefix=None):
    """Return the path of a node's installed executable.

    Raises
    ------
    FileNotFoundError
        If it is missing or not executable.
    """
    path = package_libexec(prefix) / NODE_EXECUTABLES[node]
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f'no executable {path}: run scripts/setup.sh')
    return path


def node_command(node, namespace=DEFAULT_NAMESPACE, params_files=(), parameters=None):
    """Return the command line of a node, in launch_ros's order.

    Parameters
    ----------
    node : str
        'model', 'optimiser' or 'trajectory'.
    namespace : str or None
        Absolute namespace, passed as -r __ns:=...; None: none (the node is in /).
    params_files : sequence of str or Path
        ROS parameter files, later ones overriding earlier ones.
    parameters : dict, optional
        Parameter name -> value, passed as -p name:=value (they override the files).
    """
    ros_args = ['-r', f'__ns:={namespace}'] if namespace is not None else []
    for path in params_files:
        ros_args += ['--params-file', str(path)]
    for name, value in (parameters or {}).items():
        ros_args += ['-p', f'{name}:={parameter_text(value)}']
    return [str(node_executable(node))] + (['--ros-args'] + ros_args if ros_args else [])


def start_node(node, parameters=None, params_file=None, namespace=DEFAULT_NAMESPACE,
               discovery=LOCALHOST, env=None, **popen_kwargs):
    """Start one node as a child process; return the Popen.

    Parameters
    ----------
    node : str
        'model', 'optimiser' or 'trajectory'.
    parameters : dict, optional
        Parameter name -> value (they override `params_file`).
    params_file : str or Path, optional
        ROS parameter file.
    namespace : str or None
        See node_command.
    discovery : str
        The child's ROS_AUTOMATIC_DISCOVERY_RANGE.
    env : dict, optional
        The child's environment; default: node_environment(discovery).
    **popen_kwargs
        For subprocess.Popen (stdout, stderr, process_group, ...).
    """
    command = node_command(node, namespace, [params_file] if params_file else [], parameters)
    return subprocess.Popen(command, env=env or node_environment(discovery), **popen_kwargs)


def parameter_text(value):
    """Return a -p value as rclpy reads it (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    return str(value)


def stop_processes(processes, timeout_s, signal_number=signal.SIGTERM):
    """Signal every process, wait up to `timeout_s` in all, then kill what is left.

    Returns
    -------
    list of int or None
        Each process's exit code, None for one that had to be killed.
    """
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal_number)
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
