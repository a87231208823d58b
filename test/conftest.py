"""Shared fixtures and helpers: the report's parameters and optimisation settings, seeded
random designs and configurations, the in-process command-line runner, ROS domains."""

import contextlib
import io
import json
import os
import signal

import numpy as np
import pytest

from manip_design.model import dynamics
from manip_design.model.params import Design, load_params
from manip_design.optimise import load_optimise_config

# The ROS nodes and clients of the tests talk within this process only, unless a module asks
# for loopback (private_ros_domain); never over ROS's default range, the whole subnet.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'


@pytest.fixture(scope='session')
def report_params():
    """The packaged defaults: the report's model."""
    return load_params()


@pytest.fixture(scope='session')
def params(report_params):
    """The report's model, shared by every test (its dataclasses are frozen: read only)."""
    return report_params


@pytest.fixture(scope='session')
def config():
    """The packaged optimisation settings (config/optimise.yaml), frozen: read only."""
    return load_optimise_config()


def run_cli(capsys, *argv):
    """Run manip-design in this process; return (exit code, stdout, stderr).

    Arguments are passed as str (paths, numbers); argparse's usage errors (SystemExit)
    come back as their exit code, as from the command line.
    """
    from manip_design.cli import main
    try:
        code = main([str(arg) for arg in argv])
    except SystemExit as stop:  # argparse's usage errors
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


def run_cli_json(capsys, *argv):
    """Run manip-design with --json; assert success and return the one JSON object."""
    code, out, err = run_cli(capsys, *argv, '--json')
    assert (code, err) == (0, '')
    assert out.count('\n') == 1
    return json.loads(out)


def run_cli_redirected(*argv):
    """Run manip-design in this process without capsys (e.g. per hypothesis example).

    Returns (exit code, stdout, stderr), as run_cli.
    """
    from manip_design.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(arg) for arg in argv])
        except SystemExit as stop:  # argparse's usage errors
            code = stop.code
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def rng():
    """A seeded generator, so every run draws the same cases."""
    return np.random.default_rng(20151217)


def random_designs(rng, count):
    """Return `count` assemblable designs near the report's, shape (count, 5)."""
    nominal = Design().xi
    spread = np.array([0.15, 0.15, 0.1, 0.05, 0.3])
    return nominal + rng.uniform(-1.0, 1.0, size=(count, 5)) * spread


def arm(design, mass_model):
    """Return (model, data) of the closed-form dynamics, for f(*arm(design, mass), q, ...)."""
    model = dynamics.build_model(design, mass_model)
    return model, dynamics.create_data(model)


def random_configurations(rng, count):
    """Return `count` active-joint configurations away from singularity, shape (count, 2)."""
    q1 = rng.uniform(-np.pi, np.pi, count)
    q2 = rng.uniform(0.2, np.pi - 0.2, count)
    return np.column_stack([q1, q2])


@pytest.fixture(scope='module')
def private_ros_domain():
    """Let a module's ROS processes talk over loopback only, in a ROS domain of their own."""
    from ros_processes import private_domain_id
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        patch.setenv('ROS_DOMAIN_ID', str(private_domain_id()))
        yield


# The suite's longest files (measured on 3 workers, once set up), longest first: they
# start first, so that the workers of a parallel run (pytest-xdist, --dist loadfile) finish
# together; the slow files' order for the whole suite, then the others' for --fast.
LONGEST_FILES = ('test_view_browser.py', 'test_ros_lifecycle.py', 'test_ros_stop_cycles.py',
                 'test_figures.py', 'test_ros_fuzz.py', 'test_distributed.py', 'test_pareto.py',
                 'test_install_layout.py', 'test_ros_client.py', 'test_bench_soak.py',
                 'test_ros_bursts.py', 'test_ros_call_options.py', 'test_trajectory_node.py',
                 'test_optimiser_node.py', 'test_mechanisms.py', 'test_mechanisms_commands.py',
                 'test_optimise_family.py', 'test_ros_multiprocess.py', 'test_fuzz_cli.py',
                 'test_pareto_ros.py', 'test_pareto_mechanisms.py', 'test_simulate.py',
                 'test_cli.py')


def pytest_configure(config):
    """Keep the order of LONGEST_FILES in a parallel run.

    pytest-xdist's --dist loadfile would otherwise start the files with the most tests first
    (its loadscope reorder), whatever their length: the long files of a few tests came last.
    """
    if hasattr(config.option, 'loadscopereorder'):
        config.option.loadscopereorder = False


def pytest_sessionstart(session):
    """Give SIGINT back its default action where the run inherited it ignored.

    A shell ignores SIGINT in the jobs it starts in the background, and every process they
    start inherits that: the tests that press Ctrl-C on a command or a node would then
    press it on processes that ignore it. The processes the tests start get the default.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(items):
    """Mark every test that starts ROS processes (it uses private_ros_domain) as slow.

    And run the longest files first (LONGEST_FILES), the rest in their own order.
    """
    for item in items:
        if 'private_ros_domain' in getattr(item, 'fixturenames', ()):
            item.add_marker(pytest.mark.slow)
    rank = {name: index for index, name in enumerate(LONGEST_FILES)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
