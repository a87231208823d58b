"""Design trade-offs: the exact grid front, NSGA-II over the box, the command and its figures."""

import json
import math

import numpy as np
import pytest

from manip_design.cli import main
from manip_design.errors import ParameterError
from manip_design.model.criterion_settings import CriterionSettings
from manip_design.model.params import load_params
from manip_design.optimise import load_optimise_config, optimise_brute_force
from manip_design.optimise.nsga2 import nsga2_front, Nsga2Settings
from manip_design.optimise.objectives import (evaluate_designs, GridObjectives, moving_mass,
                                              Objective, parse_objectives, smallest_abs_sine)
from manip_design.optimise.pareto import (design_front, grid_front, hypervolume, knee_index,
                                          named_members, non_dominated)
from manip_design.report.tradeoffs import tradeoff_section

THREE = ('tau_max', 'moving_mass', 'min_margin')


@pytest.fixture(scope='module')
def params():
    return load_params()


@pytest.fixture(scope='module')
def grid(params):
    """The report's grid: [L1 L2 L3 alpha], 11 values each."""
    return load_optimise_config().grid.grid(params.design.xi)


@pytest.fixture(scope='module')
def every_design(grid, params):
    """The objectives of every design of the grid, by the general path (point_values)."""
    return evaluate_designs(grid.designs(np.arange(grid.size)), params)


@pytest.fixture(scope='module')
def pair(grid, params):
    return grid_front(grid, params)


@pytest.fixture(scope='module')
def triple(grid, params):
    return grid_front(grid, params, THREE)


def members_of(front):
    return [member.as_dict() for member in front.members]


def dominates(a, b):
    return bool(np.all(a <= b) and np.any(a < b))


@pytest.mark.parametrize('objectives', [None, THREE, ('tau_max', 'min_margin')])
def test_the_front_is_exactly_the_non_dominated_feasible_designs(grid, params, every_design,
                                                                 objectives):
    front = grid_front(grid, params, objectives)
    chosen = parse_objectives(objectives)
    costs = every_design.minimised(chosen)
    feasible = np.flatnonzero(every_design.feasible)
    members = front.costs()
    assert len(members) >= 2
    assert all(member.feasible for member in front.members)
    # No member is dominated by a feasible design of the grid, nor by another member...
    for member in members:
        assert not np.any(np.all(costs[feasible] <= member, axis=1)
                          & np.any(costs[feasible] < member, axis=1))
    # ...and every feasible design is a member, dominated by one, or equal to one.
    covered = np.zeros(len(feasible), dtype=bool)
    for member in members:
        covered |= np.all(member <= costs[feasible], axis=1)
    assert covered.all()
    # The front's members are the lowest grid index of their objective vector.
    for member in front.members:
        same = np.flatnonzero(np.all(costs == costs[member.index], axis=1)
                              & every_design.feasible)
        assert member.index == same.min()


def test_torque_end_is_the_brute_force_optimum_of_table3(grid, params, pair, triple):
    brute = optimise_brute_force(grid, params)
    for front in (pair, triple):
        end = front.members[0]
        assert end.index == brute.designs[0].index
        assert end.xi == pytest.approx((0.62, 0.46, 0.28, -0.1), abs=1e-12)
        assert end.tau_max == brute.tau_max
        assert end.tau_max == pytest.approx(676.73, abs=0.005)
        assert named_members(front)['least_tau_max'] == end


def test_mass_end_is_the_lightest_feasible_design_of_a_direct_search(grid, params, pair):
    # Direct search: every design through point_values, the feasible one of least mass
    # (and of least torque among equal masses).
    xi = grid.designs(np.arange(grid.size))
    table = evaluate_designs(xi, params)
    feasible = np.flatnonzero(table.feasible)
    lightest = feasible[np.lexsort((table.tau_max[feasible], table.moving_mass[feasible]))[0]]
    end = pair.members[-1]
    assert end.index == lightest
    assert end.moving_mass == table.moving_mass[lightest]
    assert named_members(pair)['lightest'] == end
    # The moving mass: links 1-6 and the motor, without the payload (eq. 10).
    mass = params.mass
    L1, L2, L3, l, alpha = xi[lightest]  # noqa: E741
    by_hand = (np.pi * mass.r1 ** 2 * (L1 + L2) * mass.rho + mass.Mmot
               + np.pi * mass.r2 ** 2 * (L1 + L2) * mass.rho + 0.5 * l ** 2 * mass.r2 * mass.rho
               + 0.5 * L3 * l * np.cos(alpha) * mass.r1 * mass.rho)
    assert end.moving_mass == pytest.approx(by_hand, rel=1e-13)


@pytest.mark.parametrize('objectives', [None, THREE])
def test_chunked_and_in_memory_fronts_are_identical(grid, params, objectives):
    whole = grid_front(grid, params, objectives, chunk_evaluations=45 * grid.size)
    chunked = grid_front(grid, params, objectives, chunk_evaluations=45 * 97)
    assert members_of(chunked) == members_of(whole)
    assert chunked.hypervolume == whole.hypervolume
    assert chunked.evaluations == whole.evaluations == 45 * grid.size


def test_fast_and_general_objectives_agree_to_the_bit(params, every_design, grid):
    fast = GridObjectives(grid, params)
    assert fast.fast
    table = fast.evaluate(np.arange(grid.size))
    for name in ('tau_max', 'moving_mass', 'min_margin', 'feasible'):
        assert np.array_equal(getattr(table, name), getattr(every_design, name),
                              equal_nan=True), name
    screened = fast.evaluate(np.arange(grid.size), margins=False)
    assert np.array_equal(screened.feasible, every_design.feasible)
    # Five parameters, l varying too: the margins are shared across l.
    every_name = ['L1', 'L2', 'L3', 'l', 'alpha']
    five = load_optimise_config().grid.grid(params.design.xi, optimise=every_name, count=5)
    index = np.arange(five.size)
    general = evaluate_designs(five.designs(index), params)
    table = GridObjectives(five, params).evaluate(index)
    for name in ('tau_max', 'moving_mass', 'min_margin', 'feasible'):
        assert np.array_equal(getattr(table, name), getattr(general, name), equal_nan=True)


def test_smallest_abs_sine_equals_the_plain_minimum(rng):
    angles = rng.uniform(-7.0, 7.0, size=(45, 300))
    angles[3, 10] = np.nan
    angles[:, 20] = np.pi * 2          # exactly on a zero of the sine
    for phase, trig in ((0.0, np.sin), (0.5 * np.pi, np.cos)):
        assert np.array_equal(smallest_abs_sine(angles, phase),
                              np.abs(trig(angles)).min(axis=0), equal_nan=True)


def test_non_dominated_keeps_the_lowest_key_of_equal_vectors(rng):
    costs = np.array([[1.0, 5.0], [2.0, 2.0], [2.0, 2.0], [3.0, 1.0], [3.0, 3.0], [1.0, 5.0]])
    keys = np.array([7, 4, 2, 9, 1, 3])
    assert non_dominated(costs, keys).tolist() == [5, 2, 3]
    for n in (2, 3, 4):
        costs = rng.integers(0, 6, size=(200, n)).astype(float)
        kept = set(non_dominated(costs, np.arange(200)).tolist())
        for i in range(200):
            beaten = any(dominates(costs[j], costs[i])
                         or (j < i and np.array_equal(costs[j], costs[i])) for j in range(200))
            assert (i in kept) == (not beaten)


def test_hypervolume_and_knee_of_a_staircase():
    costs = np.array([[1.0, 4.0], [2.0, 2.0], [4.0, 1.0]])
    objectives = (Objective.TAU_MAX, Objective.MOVING_MASS)
    # Rectangles from the reference (5, 5): 4 x 1 + 3 x 2 + 1 x 1.
    assert hypervolume(costs, objectives, (5.0, 5.0)) == pytest.approx(11.0)
    # Costs are minimised (a margin negated); the reference is in each objective's own
    # sense: a margin of -5 is the worst counted.
    margin = (Objective.TAU_MAX, Objective.MIN_MARGIN)
    assert hypervolume(costs, margin, (5.0, -5.0)) == pytest.approx(11.0)
    assert hypervolume(costs, objectives, (1.5, 5.0)) == pytest.approx(0.5)
    assert hypervolume(costs, objectives, (0.5, 0.5)) == 0.0
    assert knee_index(costs) == 1
    with pytest.raises(ParameterError, match='one per objective'):
        hypervolume(costs, objectives, (5.0,))


def test_a_stop_returns_the_front_of_the_designs_done(grid, params, pair):
    calls = []
    progress = []
    front = grid_front(grid, params, chunk_evaluations=45 * 1000,
                       on_progress=progress.append,
                       should_stop=lambda: calls.append(1) or len(calls) > 3)
    assert front.cancelled
    assert front.designs == 3000 and len(progress) == 3
    assert progress[-1].designs == 3000 and progress[-1].total_designs == grid.size
    assert [report.generation for report in progress] == [1, 2, 3]
    assert [report.evaluations for report in progress] == [45000, 90000, 135000]
    assert all(member.index < 3000 for member in front.members)
    first = design_front(grid.designs(np.arange(3000)), params)
    assert [member.index for member in front.members] == first.index.tolist()


def test_other_criteria_take_the_general_path(grid, params):
    other = params.__class__(params.design, params.mass,
                             CriterionSettings(aggregate='mean', payloads=(0.0, 50.0)))
    assert not GridObjectives(grid, other).fast
    coarse = load_optimise_config().grid.grid(params.design.xi, count=5, step=0.04)
    front = grid_front(coarse, other)
    direct = design_front(coarse.designs(np.arange(coarse.size)), other)
    assert [member.index for member in front.members] == direct.index.tolist()
    assert front.members and all(member.feasible for member in front.members)


def test_nsga2_is_reproducible_under_its_seed_and_feasible(grid, params, pair):
    settings = Nsga2Settings(population=40, generations=15, seed=7)
    first = nsga2_front(grid, params, settings=settings)
    again = nsga2_front(grid, params, settings=settings)
    other = nsga2_front(grid, params, settings=Nsga2Settings(40, 15, 8))
    assert members_of(first) == members_of(again)
    assert members_of(first) != members_of(other)
    assert first.designs == 600 and first.evaluations == 600 * 45
    costs = first.costs()
    assert all(member.feasible for member in first.members)
    assert not any(dominates(a, b) for a in costs for b in costs)
    # Every member inside the box, l kept at the grid's base.
    for member in first.members:
        assert np.all(np.array(member.xi) >= grid.lower - 1e-12)
        assert np.all(np.array(member.xi) <= grid.upper + 1e-12)
        assert member.xi_full[3] == 0.15
        table = evaluate_designs(np.array([member.xi_full]), params)
        assert table.tau_max[0] == member.tau_max and table.feasible[0]


def test_nsga2_reaches_the_grid_front_hypervolume(grid, params, pair):
    front = nsga2_front(grid, params, settings=Nsga2Settings(100, 60, 1))
    measured = front.measured(pair.reference_point)
    assert measured.hypervolume >= 0.98 * pair.hypervolume


def test_nsga2_stops_with_the_front_so_far(grid, params):
    generations = []
    front = nsga2_front(grid, params, settings=Nsga2Settings(20, 50, 1),
                        on_progress=generations.append,
                        should_stop=lambda: len(generations) >= 3)
    assert front.cancelled and front.designs == 60
    assert [progress.generation for progress in generations] == [1, 2, 3]


@pytest.mark.parametrize('names, message', [
    (['tau_max'], 'at least two objectives'),
    (['tau_max', 'weight'], "unknown objective 'weight'"),
    (['tau_max', 'tau_max'], 'repeated'),
])
def test_bad_objectives_are_refused(names, message):
    with pytest.raises(ParameterError, match=message):
        parse_objectives(names)


@pytest.mark.parametrize('argv, message', [
    (['--objectives', 'tau_max'], 'at least two objectives'),
    (['--objectives', 'tau_max', 'cost'], "unknown objective 'cost'"),
    (['--step', '0.0005', '--count', '401'], 'more than the'),
    (['--reference', '700'], '--reference needs 2 values'),
    (['--method', 'nsga2', '--population', '2'], 'population'),
])
def test_bad_command_lines_are_one_line_and_exit_2(capsys, argv, message):
    assert main(['pareto', *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.count('\n') == 1 and message in captured.err


def test_the_command_prints_the_front_as_json_and_draws_it(capsys, tmp_path, pair):
    plot = tmp_path / 'front.png'
    assert main(['pareto', '--json', '--plot', str(plot)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload['objectives'] == ['tau_max', 'moving_mass']
    assert payload['front'] == members_of(pair)
    for member in payload['front']:
        assert set(member) >= {'xi', 'xi_full', 'tau_max', 'moving_mass', 'min_margin',
                               'feasible'}
    assert payload['hypervolume'] == pair.hypervolume
    assert payload['reference_point'] == list(pair.reference_point)
    assert payload['knee'] == pair.members[pair.knee].as_dict()
    assert payload['evaluations'] == 658845 and payload['seconds'] > 0
    assert plot.stat().st_size > 10_000


def test_the_command_measures_nsga2_beside_the_grid_front(capsys, pair):
    assert main(['pareto', '--method', 'nsga2', '--population', '30', '--generations', '10',
                 '--json']) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload['reference_point'] == list(pair.reference_point)
    assert payload['grid_hypervolume'] == pair.hypervolume
    assert payload['hypervolume_ratio'] == pytest.approx(
        payload['hypervolume'] / pair.hypervolume)
    assert payload['nsga2'] == {'population': 30, 'generations': 10, 'seed': 1}
    assert all(member['index'] == -1 for member in payload['front'])


def test_the_report_section_draws_both_figures(tmp_path, grid, params, pair, triple):
    section = tradeoff_section(grid, params, tmp_path)
    assert members_of(section.pair) == members_of(pair)
    front_data = section.figure_data['pareto_front_torque_vs_mass']
    assert front_data.tau_max.tolist() == [member.tau_max for member in pair.members]
    labels = [label for label, _, _ in front_data.marks]
    assert labels == ['nominal', 'grid optimum (least tau_max)', 'lightest feasible', 'knee']
    nominal = front_data.marks[0]
    assert nominal[1] == pytest.approx(749.05, abs=0.005)
    assert nominal[2] == moving_mass(params.design.xi, params.mass)
    assert len(front_data.arm_labels) == 3
    parallel = section.figure_data['pareto_parallel_coordinates']
    assert parallel.values.shape == (len(triple.members), 3)
    assert parallel.highlight == triple.knee
    assert np.all((parallel.scaled >= 0.0) & (parallel.scaled <= 1.0))
    assert '## Design trade-offs' in section.markdown
    assert '676.73' in section.markdown
    for stem in section.figure_data:
        assert (tmp_path / f'{stem}.png').stat().st_size > 10_000
    assert math.isfinite(section.pair.hypervolume)


@pytest.mark.slow
def test_the_dask_front_is_the_serial_front(grid, params, pair, triple):
    from manip_design.optimise.distributed import ClusterSpec, SweepCluster
    with SweepCluster(ClusterSpec(workers=2, task_evaluations=45 * 1500)) as cluster:
        for objectives, serial in ((None, pair), (THREE, triple)):
            progress = []
            front = grid_front(grid, params, objectives, chunk_evaluations=45 * 400,
                               on_progress=progress.append, cluster=cluster)
            assert members_of(front) == members_of(serial)
            assert front.hypervolume == serial.hypervolume
            assert front.evaluations == serial.evaluations and not front.cancelled
            assert len(progress) == len(cluster.ranges(grid.size, 45)) > 4
            assert progress[-1].designs == grid.size
        stopped = grid_front(grid, params, cluster=cluster, should_stop=lambda: True)
        assert stopped.cancelled and not stopped.members and stopped.designs == 0
