"""Shared fixtures: the report's parameters and seeded random designs and configurations."""

import os

import numpy as np
import pytest

from manip_design.model import dynamics
from manip_design.model.params import Design, load_params

# The ROS nodes and clients of the tests talk within this process only, unless a module asks
# for loopback (private_ros_domain); never over ROS's default range, the whole subnet.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'


@pytest.fixture(scope='session')
def report_params():
    """The packaged defaults: the report's model."""
    return load_params()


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


def pytest_collection_modifyitems(items):
    """Mark every test that starts ROS processes (it uses private_ros_domain) as slow."""
    for item in items:
        if 'private_ros_domain' in getattr(item, 'fixturenames', ()):
            item.add_marker(pytest.mark.slow)
