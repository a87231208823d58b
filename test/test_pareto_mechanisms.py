"""Design trade-offs of declared mechanisms: the exact grid front and NSGA-II, generic path."""

from dataclasses import replace
import json
import math

import numpy as np
import pytest

from manip_design.cli import main
from manip_design.mechanisms import criterion as generic
from manip_design.mechanisms.dynamics import bodies
from manip_design.mechanisms.registry import load_mechanism, mechanism_file
from manip_design.optimise.mechanism_front import (evaluate_mechanism, mechanism_grid_front,
                                                   mechanism_nsga2_front, moving_mass)
from manip_design.optimise.nsga2 import Nsga2Settings
from manip_design.optimise.objectives import parse_objectives

THREE = ('tau_max', 'moving_mass', 'min_margin')


@pytest.fixture(scope='module')
def five_bar():
    return load_mechanism('five-bar')


@pytest.fixture(scope='module')
def criterion():
    return generic.MechanismCriterion()


@pytest.fixture(scope='module')
def grid(five_bar):
    """The five-bar's default grid [a1 b1 a2 b2] cut to 5 values each: 625 designs."""
    return replace(generic.default_grid(five_bar), count=(5, 5, 5, 5))


@pytest.fixture(scope='module')
def every_design(five_bar, grid, criterion):
    """Each design of the grid evaluated directly, in grid order."""
    return evaluate_mechanism(five_bar, grid.designs(np.arange(grid.size)), criterion)[0]


def direct_front(table, objectives):
    """Return the grid indices of the feasible non-dominated designs, by pairwise comparison."""
    costs = table.minimised(parse_objectives(objectives))
    feasible = np.flatnonzero(table.feasible)
    kept = []
    for i in feasible:
        others = costs[feasible]
        at_least = np.all(others <= costs[i], axis=1)
        better = np.any(others < costs[i], axis=1)
        # Equal cost vectors: only the lowest index stays, as brute force's order says.
        equal = np.all(others == costs[i], axis=1) & (feasible < i)
        if not np.any(at_least & better) and not np.any(equal):
            kept.append(int(i))
    return set(kept)


@pytest.fixture(scope='module', params=[('tau_max', 'moving_mass'), THREE,
                                        ('tau_max', 'min_margin')])
def fronts(request, five_bar, grid, criterion):
    objectives = request.param
    return objectives, mechanism_grid_front(five_bar, grid, criterion, objectives)


def test_the_front_is_the_direct_evaluation_of_every_design(fronts, every_design):
    objectives, front = fronts
    members = {member.index for member in front.members}
    assert len(members) == len(front.members) >= 2
    assert members == direct_front(every_design, objectives)
    for member in front.members:
        assert member.feasible
        assert member.tau_max == every_design.tau_max[member.index]
        assert member.moving_mass == every_design.moving_mass[member.index]
        assert member.min_margin == every_design.min_margin[member.index]
    assert front.designs == 625 and front.evaluations == 625 * 45
    assert front.hypervolume > 0.0 and len(front.reference_point) == len(objectives)


def test_no_member_is_dominated_by_a_feasible_design(fronts, every_design):
    objectives, front = fronts
    costs = every_design.minimised(parse_objectives(objectives))[every_design.feasible]
    for member_costs in front.costs():
        dominated = np.all(costs <= member_costs, axis=1) & np.any(costs < member_costs, axis=1)
        assert not np.any(dominated)


def test_the_torque_end_is_brute_force_optimum(five_bar, grid, criterion):
    front = mechanism_grid_front(five_bar, grid, criterion, THREE)
    brute = generic.grid_search(five_bar, grid, criterion, 'brute')
    least = min(front.members, key=lambda member: (member.tau_max, member.index))
    assert least.xi_full == pytest.approx(brute.xi_full, abs=1e-12)
    assert least.tau_max == pytest.approx(brute.summary.tau_max, rel=1e-12)
    assert brute.summary.feasible


def test_the_mass_end_is_the_lightest_feasible_design(five_bar, grid, criterion,
                                                      every_design):
    front = mechanism_grid_front(five_bar, grid, criterion)
    masses = np.where(every_design.feasible, every_design.moving_mass, np.inf)
    lightest = int(np.argmin(masses))
    assert front.members[-1].index == lightest
    assert front.members[-1].moving_mass == masses[lightest]


def test_the_moving_mass_is_the_links_without_the_payload(five_bar):
    xi = np.array([[0.5, 0.7, 0.45, 0.65, 0.2], [0.3, 0.9, 0.5, 0.5, 0.1]])
    # Four solid cylinders: rho pi r^2 L with r1 = 0.05 (a1, a2) and r2 = 0.03 (b1, b2).
    expected = 2800.0 * math.pi * (0.05 ** 2 * (xi[:, 0] + xi[:, 2])
                                   + 0.03 ** 2 * (xi[:, 1] + xi[:, 3]))
    assert moving_mass(five_bar, xi) == pytest.approx(expected, rel=1e-12)


def test_a_payload_folded_into_a_link_is_left_out():
    # The base-drive file adds M to link 6's derived mass m6.
    mechanism = load_mechanism('pallet-loader-base-drive')
    xi = np.array([mechanism.spec.nominal])
    every = bodies(mechanism, mechanism.values(xi), 1)
    total = float(np.sum(every.mass))
    assert moving_mass(mechanism, xi)[0] == pytest.approx(total - 50.0, rel=1e-12)


def test_the_front_does_not_depend_on_the_chunks(five_bar, grid, criterion):
    whole = mechanism_grid_front(five_bar, grid, criterion, THREE)
    chunks = []
    small = mechanism_grid_front(five_bar, grid, criterion, THREE, chunk_evaluations=45 * 7,
                                 on_progress=chunks.append)
    assert small.members == whole.members
    assert len(chunks) == -(-625 // 7) and chunks[-1].designs == 625


def test_a_stop_returns_the_front_so_far(five_bar, grid, criterion):
    asked = []

    def should_stop():
        asked.append(1)
        return len(asked) > 2

    front = mechanism_grid_front(five_bar, grid, criterion, chunk_evaluations=45 * 100,
                                 should_stop=should_stop)
    assert front.cancelled and front.designs == 200


def test_nsga2_over_the_box_is_reproducible_and_feasible(five_bar, grid, criterion):
    settings = Nsga2Settings(population=12, generations=4, seed=3)
    first = mechanism_nsga2_front(five_bar, grid, criterion, THREE, settings)
    second = mechanism_nsga2_front(five_bar, grid, criterion, THREE, settings)
    assert first.members == second.members and first.members
    assert first.designs == 48
    lower, upper = grid.lower, grid.upper
    for member in first.members:
        assert member.feasible and member.index == -1
        assert np.all(np.array(member.xi) >= lower) and np.all(np.array(member.xi) <= upper)
        table, violation = evaluate_mechanism(five_bar, [member.xi_full], criterion)
        assert violation[0] == 0.0 and table.tau_max[0] == member.tau_max


def test_a_user_file_through_the_command(capsys, tmp_path):
    # The five-bar of another density: the same front, every moving mass scaled.
    text = mechanism_file('five-bar').read_text()
    assert 'rho: 2800.0' in text
    path = tmp_path / 'steel-five-bar.yaml'
    path.write_text(text.replace('name: five-bar', 'name: steel-five-bar')
                    .replace('rho: 2800.0', 'rho: 7850.0'))
    argv = ['pareto', '--count', '3', '--objectives', *THREE, '--json']
    assert main([*argv, '--mechanism', str(path)]) == 0
    steel = json.loads(capsys.readouterr().out)
    assert main([*argv, '--mechanism', 'five-bar']) == 0
    aluminium = json.loads(capsys.readouterr().out)
    assert steel['mechanism'] == 'steel-five-bar' and steel['grid']['size'] == 81
    assert steel['front'] and all(member['feasible'] for member in steel['front'])
    assert len(steel['front'][0]['xi_full']) == 5 and steel['names'] == ['a1', 'b1', 'a2', 'b2']
    by_index = {member['index']: member for member in aluminium['front']}
    for member in steel['front']:
        if member['index'] in by_index:
            assert member['moving_mass'] == pytest.approx(
                by_index[member['index']]['moving_mass'] * 7850.0 / 2800.0, rel=1e-12)
    assert steel['named']['lightest']['moving_mass'] == pytest.approx(
        aluminium['named']['lightest']['moving_mass'] * 7850.0 / 2800.0, rel=1e-12)


def test_the_command_runs_nsga2_beside_the_grid_front(capsys):
    assert main(['pareto', '--mechanism', 'five-bar', '--count', '3', '--method', 'nsga2',
                 '--population', '8', '--generations', '3', '--json']) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload['method'] == 'nsga2' and payload['designs'] == 24
    assert payload['grid_front_size'] >= 1 and payload['hypervolume_ratio'] is not None


@pytest.mark.parametrize('argv, message', [
    (['--objectives', 'tau_max'], 'at least two objectives'),
    (['--objectives', 'tau_max', 'cost'], "unknown objective 'cost'"),
    (['--plot', 'front.png'], "--plot is the pallet loader's"),
    (['--workers', '2'], "--workers is the pallet loader's"),
    (['--reference', '300'], '--reference needs 2 values'),
    (['--criterion', 'path-peak'], 'needs the task path'),
    (['--count', '4'], 'odd'),
    (['--payload', '10'], "--payload belongs to the pallet loader's"),
])
def test_bad_command_lines_are_one_line_and_exit_2(capsys, argv, message):
    assert main(['pareto', '--mechanism', 'five-bar', *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.count('\n') == 1 and message in captured.err


def test_a_broken_mechanism_file_is_one_line_and_exit_2(capsys, tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('name: broken\nparameters: []\n')
    assert main(['pareto', '--mechanism', str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == '' and captured.err.count('\n') == 1


def test_the_pallet_loader_file_on_the_generic_path_agrees_with_its_closed_forms(capsys):
    argv = ['pareto', '--count', '3', '--json']
    assert main([*argv, '--mechanism', 'pallet-loader', '--solver', 'generic']) == 0
    declared = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    closed = json.loads(capsys.readouterr().out)
    assert declared['solver'] == 'generic' and 'solver' not in closed
    # The torque end: the same design, torque and mass (links 1-6 and Mmot, no payload).
    first, second = declared['named']['least_tau_max'], closed['named']['least_tau_max']
    assert first['xi_full'] == pytest.approx(second['xi_full'], abs=1e-12)
    assert first['tau_max'] == pytest.approx(second['tau_max'], rel=1e-9)
    assert first['moving_mass'] == pytest.approx(second['moving_mass'], rel=1e-12)
    assert declared['named']['lightest']['moving_mass'] == pytest.approx(
        closed['named']['lightest']['moving_mass'], rel=1e-12)
