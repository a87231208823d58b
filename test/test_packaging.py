"""Packaging: the core never imports ROS (the ROS commands only in their handlers), and there
is one version string."""

import ast
from importlib import metadata
from pathlib import Path
import re
import subprocess
import sys

import manip_design

PACKAGE_DIR = Path(manip_design.__file__).parent
ROOT = Path(__file__).resolve().parents[1]
ROS_MODULES = ('rclpy', 'rosidl', 'builtin_interfaces', 'std_msgs', 'sensor_msgs',
               'geometry_msgs', 'action_msgs', 'launch', 'ament_index_python')
ROS_SUBPACKAGES = ('ros', 'msg', 'srv', 'action')
# The command modules of the ROS commands: the ROS layer (rclpy, manip_design.ros) only
# inside their command handlers, never at their top level, which the tests below check.
ROS_COMMAND_MODULES = ('cli/ros_commands.py', 'cli/record_commands.py')
# Modules of the ROS layer outside ros/: the view's follow mode (its command imports it in
# --follow only).
ROS_LAYER_MODULES = (Path('view', 'follow.py'),)


def core_modules():
    for path in sorted(PACKAGE_DIR.rglob('*.py')):
        relative = path.relative_to(PACKAGE_DIR)
        if relative.parts[0] not in ROS_SUBPACKAGES and relative not in ROS_LAYER_MODULES:
            yield path


def imported_names(path, top_level_only=False):
    tree = ast.parse(path.read_text(encoding='utf-8'))
    for node in (tree.body if top_level_only else ast.walk(tree)):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ''
            yield module
            if node.level and not module:
                yield from (alias.name for alias in node.names)
            if module.split('.')[-1] == 'ros':
                # from ..ros import bringup: the module imported is ros.bringup.
                yield from (f'{module}.{alias.name}' for alias in node.names)


def test_core_sources_import_no_ros():
    offenders = []
    for path in core_modules():
        relative = path.relative_to(PACKAGE_DIR).as_posix()
        names = set(imported_names(path, top_level_only=relative in ROS_COMMAND_MODULES))
        for name in names:
            top = name.split('.')[0]
            if top in ROS_MODULES or top in ROS_SUBPACKAGES or name.startswith(
                    tuple(f'manip_design.{sub}' for sub in ROS_SUBPACKAGES)):
                offenders.append(f'{path.relative_to(PACKAGE_DIR)}: {name}')
    assert not offenders, offenders


def test_importing_the_core_loads_no_ros_module():
    modules = sorted('manip_design.' + '.'.join(path.relative_to(PACKAGE_DIR).with_suffix(
        '').parts) for path in core_modules() if path.name != '__init__.py')
    # Building the command line imports every command module, the ROS commands included.
    modules += ['manip_design.cli']
    script = ('import sys\n' + ''.join(f'import {name}\n' for name in modules)
              + 'manip_design.cli.build_parser()\n'
              + f'print(sorted(m for m in sys.modules if m.split(".")[0] in {ROS_MODULES!r}))')
    output = subprocess.run([sys.executable, '-c', script], check=True, capture_output=True,
                            text=True).stdout
    assert output.strip() == '[]'


def test_one_version_string():
    package_xml = (ROOT / 'package.xml').read_text(encoding='utf-8')
    version = re.search(r'<version>([^<]+)</version>', package_xml).group(1)
    assert metadata.version('manip_design') == version
    assert manip_design.__version__ == version


def environment_writes(path):
    """Yield the lines of `path` that change os.environ (assignments, deletions, setdefault,
    update, pop, putenv)."""
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        targets = []
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.Delete)):
            targets = node.targets if hasattr(node, 'targets') else [node.target]
        for target in targets:
            if isinstance(target, ast.Subscript) and ast.unparse(target.value) == 'os.environ':
                yield node.lineno
        if isinstance(node, ast.Call):
            function = ast.unparse(node.func)
            if function in ('os.putenv', 'os.unsetenv') or (
                    function.startswith('os.environ.') and function.split('.')[-1] in (
                        'setdefault', 'update', 'pop', 'popitem', 'clear')):
                yield node.lineno


def test_the_package_leaves_the_environment_alone():
    # Discovery (ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_STATIC_PEERS, ROS_DOMAIN_ID) is the
    # user's: only the tests, scripts and benchmarks set it, for the processes they start.
    writes = [f'{path.relative_to(PACKAGE_DIR)}:{line}'
              for path in sorted(PACKAGE_DIR.rglob('*.py')) for line in environment_writes(path)]
    assert writes == []
    # The check itself finds what it looks for.
    assert list(environment_writes(ROOT / 'test' / 'ros_helpers.py'))


def test_the_ros_layer_never_imports_the_command_line():
    offenders = [f'{path.relative_to(PACKAGE_DIR)}: {name}'
                 for path in sorted((PACKAGE_DIR / 'ros').rglob('*.py'))
                 for name in imported_names(path)
                 if name == 'cli' or name.startswith(('cli.', 'manip_design.cli'))]
    assert not offenders, offenders
