"""The install layout ros2 launch and ros2 run rely on, from the set-up and from colcon.

`ros2 launch manip_design manip_design.launch.py` finds the launch file by walking
get_package_share_directory('manip_design'); launch_ros finds each node's executable with
`which(executable, path=get_package_prefix('manip_design') + '/lib/manip_design')`;
`ros2 pkg executables` lists every executable file under that folder. The tests below resolve
everything the same way, with ament_index_python, in the virtual environment the set-up made
and in a workspace built with colcon. Also the parameter file's /**/NODE keys under a pushed
namespace.
"""

import ast
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

from ament_index_python.packages import (
    get_package_prefix, get_package_share_directory, get_resource)
import pytest
import rclpy
from ros_processes import node_environment, NODE_EXECUTABLES
import yaml

from manip_design.model.kinematics import dgm
from manip_design.model.params import Design
from manip_design.ros.bringup import NODES

PACKAGE = 'manip_design'
ROOT = Path(__file__).resolve().parents[1]
LAUNCH_NAME = 'manip_design.launch.py'
LAUNCH_FILE = ROOT / 'launch' / LAUNCH_NAME
PARAMS_FILE = ROOT / 'config' / 'nodes.yaml'
LAUNCH_ARGUMENTS = {'namespace': 'manip_design', 'params_file': None, 'use_sim_time': 'false',
                    'log_level': 'info', 'autostart': 'true', 'mechanism': 'pallet-loader'}
# What a colcon build from nothing may take here at most (55 s on two idle cores; built
# again on the set-up's workspace, a few seconds).
COLCON_DEADLINE_S = 300.0
NODE_DEADLINE_S = 30.0


def launch_tree():
    return ast.parse(LAUNCH_FILE.read_text(encoding='utf-8'))


def launch_executables():
    """Return the executables the launch file names (its EXECUTABLES tuple)."""
    assignment = next(node for node in ast.walk(launch_tree()) if isinstance(node, ast.Assign)
                      and getattr(node.targets[0], 'id', None) == 'EXECUTABLES')
    return [item.value for item in assignment.value.elts]


def launch_arguments():
    """Return the launch file's DeclareLaunchArgument names and literal defaults."""
    arguments = {}
    for node in ast.walk(launch_tree()):
        if (isinstance(node, ast.Call) and getattr(node.func, 'id', None)
                == 'DeclareLaunchArgument'):
            default = next(keyword.value for keyword in node.keywords
                           if keyword.arg == 'default_value')
            arguments[node.args[0].value] = (default.value if isinstance(default, ast.Constant)
                                             else None)
    return arguments


def share_file(share, name):
    """Return the one file called `name` under `share`, as ros2launch looks it up."""
    found = [Path(folder) / name for folder, _, files in os.walk(share) if name in files]
    assert len(found) == 1, found
    return found[0]


def package_executables(prefix):
    """Return the names of the executables under <prefix>/lib/manip_design (ros2 pkg)."""
    libexec = Path(prefix) / 'lib' / PACKAGE
    return sorted(path.name for path in libexec.rglob('*')
                  if path.is_file() and os.access(path, os.X_OK))


def assert_layout(prefix):
    """Check the layout of the install prefix `prefix`, resolved through the ament index."""
    assert get_resource('packages', PACKAGE)[1] == str(prefix)
    assert Path(get_package_prefix(PACKAGE)) == Path(prefix)
    share = Path(get_package_share_directory(PACKAGE))
    assert share == Path(prefix) / 'share' / PACKAGE
    # The installed files are the source's, not a stale copy.
    for source, installed in ((LAUNCH_FILE, share_file(share, LAUNCH_NAME)),
                              (PARAMS_FILE, share / 'config' / 'nodes.yaml'),
                              (ROOT / 'package.xml', share / 'package.xml')):
        assert installed.read_bytes() == source.read_bytes(), installed
    for config in (ROOT / 'config').glob('*.yaml'):
        assert (share / 'config' / config.name).read_bytes() == config.read_bytes()
    libexec = Path(get_package_prefix(PACKAGE)) / 'lib' / PACKAGE
    for executable in launch_executables():
        assert shutil.which(executable, path=str(libexec)) == str(libexec / executable)
    assert package_executables(prefix) == sorted(launch_executables())


def test_launch_file_names_the_node_executables_and_its_arguments():
    assert sorted(launch_executables()) == sorted(NODE_EXECUTABLES.values())
    arguments = launch_arguments()
    assert set(arguments) == set(LAUNCH_ARGUMENTS)
    for name, default in LAUNCH_ARGUMENTS.items():
        if default is not None:
            assert arguments[name] == default, name


def test_the_set_up_installs_the_launch_layout(monkeypatch):
    # What a user's environment says once the virtual environment is on AMENT_PREFIX_PATH.
    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    assert_layout(Path(sys.prefix))


def test_parameter_file_sections_hold_in_any_namespace():
    """Every section of config/nodes.yaml reaches its node in a pushed namespace /cell1."""
    sections = yaml.safe_load(PARAMS_FILE.read_text(encoding='utf-8'))
    context = rclpy.Context()
    rclpy.init(args=['test', '--ros-args', '-r', '__ns:=/cell1', '--params-file',
                     str(PARAMS_FILE)], context=context)
    nodes = {}
    try:
        for factory in NODES:
            node = factory(context=context)
            assert node.get_namespace() == '/cell1'
            nodes[node.get_name()] = node
        for section, content in sections.items():
            assert section == '/**' or section.startswith('/**/'), section
            targets = (list(nodes.values()) if section == '/**'
                       else [nodes[section.removeprefix('/**/')]])
            for name, value in content['ros__parameters'].items():
                for node in targets:
                    assert node.has_parameter(name), (section, name)
                    assert node.get_parameter(name).value == value
    finally:
        for node in nodes.values():
            node.destroy_node()
        context.try_shutdown()


def run_refused(command, env):
    """Run a node executable with an invalid parameter; return its stderr (exit code 2)."""
    result = subprocess.run(command + ['--ros-args', '-p', 'design.l1:=-1.0'], env=env,
                            capture_output=True, text=True, timeout=NODE_DEADLINE_S)
    assert result.returncode == 2, result.stderr
    return result.stderr


@pytest.mark.slow
def test_installed_node_executables_run():
    """Each executable of lib/manip_design starts its node and refuses a bad parameter."""
    env = node_environment('OFF', duplicate_wait_s=0)
    for executable in launch_executables():
        error = run_refused([str(Path(sys.prefix) / 'lib' / PACKAGE / executable)], env)
        assert error.startswith('manip_design: error: ') and 'design.l1' in error
        assert error.count('\n') == 1 and 'Traceback' not in error


@pytest.mark.slow
def test_colcon_build_installs_the_same_layout(tmp_path, monkeypatch):
    """colcon build: interfaces, launch layout, executables, the CLI.

    The set-up has built the workspace build/colcon from nothing; built again here, colcon
    rebuilds what the source has changed since (all of it where the set-up has not run).
    """
    workspace = ROOT / 'build' / 'colcon'
    env = node_environment('OFF', duplicate_wait_s=0)
    log = tmp_path / 'colcon.log'
    with open(log, 'w', encoding='utf-8') as stream:
        result = subprocess.run(
            ['bash', str(ROOT / 'scripts' / 'colcon_build.sh')], env=env, stdout=stream,
            stderr=subprocess.STDOUT, timeout=COLCON_DEADLINE_S)
    assert result.returncode == 0, log.read_text(encoding='utf-8')[-4000:]
    prefix = workspace / 'install' / PACKAGE
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}{os.pathsep}{sys.prefix}')
    assert_layout(prefix)
    assert os.access(prefix / 'bin' / 'manip-design', os.X_OK)

    # As a user would: source the workspace, then run Python, the CLI and a node from it.
    python = Path(sys.prefix) / 'bin' / 'python'
    imports = ('import manip_design.msg, manip_design.srv, manip_design.action, '
               'manip_design.ros.model_node as node; '
               'print(node.__file__, manip_design.srv.__file__, manip_design.action.__file__, '
               "sep='\\n')")
    script = (f'. install/setup.bash && {python} -c "{imports}" && command -v manip-design && '
              'manip-design dgm 0.5 1.2 --json && '
              f'{prefix / "lib" / PACKAGE / "manip-design-model-node"} --ros-args '
              '-p design.l1:=-1.0; echo "exit $?"')
    result = subprocess.run(['bash', '-c', script], cwd=workspace, env=env, capture_output=True,
                            text=True, timeout=NODE_DEADLINE_S)
    lines = result.stdout.splitlines()
    assert result.returncode == 0, result.stderr
    for line in lines[:4]:
        assert Path(line).is_relative_to(prefix), line
    assert json.loads(lines[4])['x'] == pytest.approx(dgm([0.5, 1.2], Design())[0])
    assert lines[5] == 'exit 2'
    assert result.stderr.startswith('manip_design: error: design.l1 ')
    assert result.stderr.count('\n') == 1
