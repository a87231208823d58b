"""The figures the README publishes, recomputed: its tables must stay what the code computes.

Each value is compared at the precision the README prints it with. A change of the model
or of an optimiser that moves one of them must update the README in the same commit.
"""

import contextlib
import json

import numpy as np
import pytest

from manip_design.cli import main
from manip_design.model.params import Design, load_params
from manip_design.motion.trajectory import (
    load_trajectory_config, plan_trajectory, sample_trajectory)

# The README's Table 3 (report inertia reading): label, [L1 L2 L3 alpha] to 4 decimals,
# 1/min J to 2 decimals, evaluations.
TABLE_3 = (
    ('nominal (grid centre)', (0.6, 0.5, 0.2, 0.0), 749.05, 45),
    ('grid optimum (brute force)', (0.62, 0.46, 0.28, -0.1), 676.73, 658845),
    ('grid optimum (culling)', (0.62, 0.46, 0.28, -0.1), 676.73, 27032),
    ('Nelder-Mead from the grid optimum', (0.6115, 0.4306, 0.2908, -0.0398), 665.81, 8865),
    ('epigraph SLSQP, within the grid box', (0.6070, 0.4351, 0.2962, -0.1000), 659.79, 2430),
    ('epigraph SLSQP, unbounded', (0.5559, 0.4513, 0.3174, -0.4096), 640.16, 4905),
)
# The README's paragraph on the physical inertia reading: row, design, 1/min J to 1 decimal.
PHYSICAL = (
    ('nominal (grid centre)', (0.6, 0.5, 0.2, 0.0), 741.2),
    ('grid optimum (brute force)', (0.60, 0.44, 0.28, -0.1), 668.8),
    ('epigraph SLSQP, unbounded', (0.5527, 0.4478, 0.3189, -0.4114), 632.0),
)
# Peak torque norm along the demo trajectory (N m, 1 decimal): nominal, grid optimum and
# the unbounded epigraph optimum.
PEAK_TORQUE_NORMS = (612.6, 549.6, 501.4)


@pytest.fixture(scope='module')
def rows(tmp_path_factory):
    """The JSON rows of `manip-design table`, for each inertia reading."""
    return {reading: _table_rows(tmp_path_factory, reading) for reading in ('report', 'physical')}


def _table_rows(tmp_path_factory, reading):
    path = tmp_path_factory.mktemp('table') / 'out.json'
    with open(path, 'w', encoding='utf-8') as stream, contextlib.redirect_stdout(stream):
        assert main(['table', '--json', '--inertia', reading]) == 0
    return {row['label']: row for row in json.loads(path.read_text(encoding='utf-8'))['rows']}


@pytest.mark.parametrize('label, xi, tau_max, evaluations', TABLE_3)
def test_table_3_of_the_readme(rows, label, xi, tau_max, evaluations):
    row = rows['report'][label]
    assert np.round(row['xi'], 4).tolist() == pytest.approx(xi, abs=1e-12)
    assert round(row['tau_max'], 2) == tau_max
    assert row['feasible'] and row['evaluations'] == evaluations


@pytest.mark.parametrize('label, xi, tau_max', PHYSICAL)
def test_the_physical_reading_of_the_readme(rows, label, xi, tau_max):
    row = rows['physical'][label]
    assert np.round(row['xi'], 4).tolist() == pytest.approx(xi, abs=1e-12)
    assert round(row['tau_max'], 1) == tau_max


def test_the_peak_torques_of_the_readme(rows):
    params = load_params()
    config = load_trajectory_config()
    designs = [rows['report'][label]['xi_full'] for label in (
        'nominal (grid centre)', 'grid optimum (brute force)', 'epigraph SLSQP, unbounded')]
    peaks = [sample_trajectory(config.plan(), params.with_design(Design.from_xi(xi)),
                               config.rate_hz).peak_tau_norm_nm for xi in designs]
    assert [round(peak, 1) for peak in peaks] == list(PEAK_TORQUE_NORMS)


# The README's paragraph on the end-effector force: peak torque norm along the demo path
# (N m, 1 decimal) for the nominal design and the grid optimum, per force F (N).
PEAK_TORQUE_NORMS_WITH_FORCE = {(0.0, -200.0): (461.1, 419.3), (0.0, 200.0): (764.7, 680.4)}


@pytest.mark.parametrize('force, expected', PEAK_TORQUE_NORMS_WITH_FORCE.items())
def test_the_peak_torques_with_a_force_of_the_readme(force, expected):
    params = load_params()
    config = load_trajectory_config()
    plan = plan_trajectory(config.points, config.v_max_mps, config.a_max_mps2, force)
    peaks = [sample_trajectory(plan, params.with_design(Design.from_xi(xi)),
                               config.rate_hz).peak_tau_norm_nm
             for xi in ([0.6, 0.5, 0.2, 0.15, 0.0], [0.62, 0.46, 0.28, 0.15, -0.1])]
    assert [round(peak, 1) for peak in peaks] == list(expected)
