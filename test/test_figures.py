"""The report's figures and report.md: files, pixel sizes, and the plotted numbers."""

import contextlib
import io
import json
import struct

from conftest import random_configurations, run_cli
import numpy as np
import pytest

from manip_design.cli import main, trajectory_commands
from manip_design.criteria.criterion import min_criterion, point_values
from manip_design.errors import InputError, UnreachableError
from manip_design.model.kinematics import dgm, igm, passive_joints
from manip_design.model.params import Design
from manip_design.motion.trajectory import load_trajectory_config, sample_trajectory
from manip_design.optimise.results import Method
from manip_design.optimise.settings import load_optimise_config
from manip_design.report import figures
from manip_design.report.document import (
    Compare, compared_local_steps, distinct_poses, ReportFigure, ReportStep, write_report)

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
# Values recomputed by the same float64 code path: identical but for summation order.
TIGHT = 1e-12
EXPECTED_SIZE_IN = {
    ReportFigure.CRITERION_GLOBAL: figures.CRITERION_FIGURE_SIZE_IN,
    ReportFigure.CRITERION_LOCAL: figures.CRITERION_FIGURE_SIZE_IN,
    ReportFigure.TORQUES_GLOBAL: figures.TORQUE_FIGURE_SIZE_IN,
    ReportFigure.TORQUES_LOCAL: figures.TORQUE_FIGURE_SIZE_IN,
    ReportFigure.PARAMETERS_GLOBAL: figures.PARAMETER_FIGURE_SIZE_IN,
    ReportFigure.PARAMETERS_LOCAL: figures.PARAMETER_FIGURE_SIZE_IN,
    ReportFigure.CRITERION_NELDER_MEAD: figures.CRITERION_FIGURE_SIZE_IN,
    ReportFigure.TORQUES_NELDER_MEAD: figures.TORQUE_FIGURE_SIZE_IN,
    ReportFigure.PARAMETERS_NELDER_MEAD: figures.PARAMETER_FIGURE_SIZE_IN,
    # Three or four designs: two columns, two rows.
    ReportFigure.ARM: tuple(2 * side for side in figures.ARM_PANEL_SIZE_IN),
    ReportFigure.PARETO_FRONT: figures.PARETO_FIGURE_SIZE_IN,
    ReportFigure.PARETO_PARALLEL: figures.PARALLEL_FIGURE_SIZE_IN,
}
COMPARISONS = {
    ReportFigure.CRITERION_GLOBAL: (0, 1), ReportFigure.TORQUES_GLOBAL: (0, 1),
    ReportFigure.PARAMETERS_GLOBAL: (0, 1), ReportFigure.CRITERION_LOCAL: (1, 3),
    ReportFigure.TORQUES_LOCAL: (1, 3), ReportFigure.PARAMETERS_LOCAL: (1, 3),
    # The report's own local step: its Nelder-Mead optimum, row 2.
    ReportFigure.CRITERION_NELDER_MEAD: (1, 2), ReportFigure.TORQUES_NELDER_MEAD: (1, 2),
    ReportFigure.PARAMETERS_NELDER_MEAD: (1, 2),
}
NELDER_MEAD_FIGURES = {ReportFigure.CRITERION_NELDER_MEAD, ReportFigure.TORQUES_NELDER_MEAD,
                       ReportFigure.PARAMETERS_NELDER_MEAD}

# The report run draws every figure: slow, skipped by scripts/test.sh --fast.
pytestmark = pytest.mark.slow


def png_size(path):
    """Return (width, height) from a PNG's IHDR chunk."""
    with open(path, 'rb') as stream:
        header = stream.read(24)
    assert header[:8] == PNG_SIGNATURE and header[12:16] == b'IHDR'
    return struct.unpack('>II', header[16:24])


def run_report(out_dir, *argv):
    """Run `manip-design report --json` with `argv`; return it with the ReportResult it made."""
    results = []

    def keep(*args, **kwargs):
        results.append(write_report(*args, **kwargs))
        return results[-1]

    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(trajectory_commands, 'write_report', keep)
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            code = main(['report', '--out', str(out_dir), '--json', *argv])
    assert code == 0
    return {'result': results[0], 'payload': json.loads(stdout.getvalue()),
            'stderr': stderr.getvalue(), 'out_dir': out_dir}


@pytest.fixture(scope='module')
def report_run(tmp_path_factory):
    """One run of `manip-design report --json` (the default --compare best)."""
    return run_report(tmp_path_factory.mktemp('report'))


@pytest.fixture(scope='module')
def both_run(tmp_path_factory):
    """One run of `manip-design report --json --compare both`."""
    return run_report(tmp_path_factory.mktemp('report_both'), '--compare', 'both')


@pytest.fixture(scope='module')
def runs(report_run, both_run):
    return (report_run, both_run)


@pytest.fixture(scope='module')
def grid(report_params):
    return load_optimise_config().grid.grid(report_params.design.xi)


def params_of(report_params, row):
    return report_params.with_design(Design.from_xi(row.xi_full))


def test_every_figure_is_a_png_of_the_expected_size(report_run, both_run):
    # By default the figures of before --compare; both adds the report's Nelder-Mead set.
    assert set(report_run['result'].figures) == set(ReportFigure) - NELDER_MEAD_FIGURES
    assert set(both_run['result'].figures) == set(ReportFigure)
    for run in (report_run, both_run):
        for figure, path in run['result'].figures.items():
            assert path.parent == run['out_dir'] and path.name == figure.file_name
            assert path.stat().st_size > 10_000  # drawn, not blank
            assert png_size(path) == figures.pixel_size(EXPECTED_SIZE_IN[figure])


def test_compare_both_draws_the_reports_optimum_beside_the_projects_best(report_run,
                                                                         both_run):
    default, both = report_run['result'], both_run['result']
    assert [row.label for row in both.rows][2] == 'Nelder-Mead optimum'
    # The project's best figures are the default's, to the bit.
    for figure in set(default.figure_data) - {ReportFigure.ARM}:
        for name in ('torque_bound_nm', 'tau_nm', 'before', 'after'):
            if hasattr(default.figure_data[figure], name):
                np.testing.assert_array_equal(getattr(both.figure_data[figure], name),
                                              getattr(default.figure_data[figure], name))
    text = both.markdown.read_text(encoding='utf-8')
    for figure in NELDER_MEAD_FIGURES:
        assert "Nelder-Mead optimum (the report's procedure)" in text
        assert f']({figure.file_name})' in text
    assert both_run['payload']['figures'][ReportFigure.TORQUES_NELDER_MEAD.value] == str(
        both.figures[ReportFigure.TORQUES_NELDER_MEAD])


def test_compare_report_draws_only_the_reports_local_step():
    assert compared_local_steps(Compare.REPORT, Method.EPIGRAPH) == [
        ('NELDER_MEAD', ReportStep.NELDER_MEAD)]
    assert compared_local_steps(Compare.BEST, Method.EPIGRAPH) == [
        ('LOCAL', ReportStep.EPIGRAPH)]
    assert compared_local_steps('both', Method.NELDER_MEAD) == [
        ('LOCAL', ReportStep.NELDER_MEAD), ('NELDER_MEAD', ReportStep.NELDER_MEAD)]


def test_a_bad_compare_is_one_line_and_exit_2(tmp_path, capsys):
    code, out, err = run_cli(capsys, 'report', '--out', tmp_path / 'r', '--compare', 'mine')
    assert code == 2 and out == '' and len(err.splitlines()) == 1 and '--compare' in err


def test_report_animates_the_arm_nominal_beside_the_optimum(report_run):
    result = report_run['result']
    moving = result.animation
    path = report_run['out_dir'] / 'arm_animation.gif'
    assert moving.path == str(path) and report_run['payload']['animation'] == str(path)
    with open(path, 'rb') as stream:
        assert stream.read(6) == b'GIF89a'
    assert moving.labels == (result.rows[0].label, result.rows[-1].label)
    for column, row in ((0, result.rows[0]), (1, result.rows[-1])):
        np.testing.assert_allclose(moving.end_points[column],
                                   row.samples.x_ee[moving.frame_indices], atol=1e-12)
    assert '](arm_animation.gif)' in result.markdown.read_text(encoding='utf-8')


def test_report_markdown_shows_every_figure_and_the_computed_numbers(report_run):
    result = report_run['result']
    text = result.markdown.read_text(encoding='utf-8')
    for figure in ReportFigure:
        assert (f']({figure.file_name})' in text) is (figure in result.figures)
    for row in result.rows:
        assert f'| {row.label} | {row.method} |' in text
        assert f'{row.tau_max:.1f}' in text and f'{row.peak_tau_norm_nm:.1f}' in text
    assert '/' + report_run['out_dir'].name not in text  # relative links only


def test_cli_prints_the_files_the_rows_and_the_steps(report_run):
    payload, result = report_run['payload'], report_run['result']
    assert payload['report'] == str(result.markdown)
    assert payload['figures'] == {figure.value: str(path)
                                  for figure, path in result.figures.items()}
    assert [row['tau_max'] for row in payload['rows']] == [row.tau_max for row in result.rows]
    steps = [line.removeprefix('[report] ') for line in report_run['stderr'].splitlines()]
    assert steps == [step.value for step in ReportStep]


def test_table_rows_are_the_brute_force_optimum_and_never_worse_locally(
        report_run, report_params, grid):
    nominal, grid_row, nelder_mead, epigraph = report_run['result'].rows
    designs = grid.designs(np.arange(grid.size))
    minima = min_criterion(designs, report_params.mass, report_params.criterion)
    np.testing.assert_allclose(grid_row.xi_full, designs[np.argmax(minima)], rtol=0, atol=TIGHT)
    assert grid_row.min_J == pytest.approx(minima.max(), rel=TIGHT)
    nominal_min = min_criterion(report_params.design.xi[None, :], report_params.mass,
                                report_params.criterion)[0]
    assert nominal.min_J == pytest.approx(nominal_min, rel=TIGHT)
    for local in (nelder_mead, epigraph):
        assert local.min_J >= grid_row.min_J and local.feasible


def test_peak_torques_are_the_trajectory_of_each_design(report_run, report_params):
    config = load_trajectory_config()
    for row in report_run['result'].rows:
        samples = sample_trajectory(config.plan(), params_of(report_params, row),
                                    config.rate_hz)
        np.testing.assert_allclose(row.peak_tau_nm, samples.peak_tau_nm, rtol=TIGHT)
        assert row.peak_tau_norm_nm == pytest.approx(samples.peak_tau_norm_nm, rel=TIGHT)


def drawn(runs, kind):
    """Yield (ReportResult, figure) of every comparison figure of `kind` the runs drew."""
    for run in runs:
        result = run['result']
        for figure in COMPARISONS:
            if figure.name.startswith(kind) and figure in result.figure_data:
                yield result, figure


def test_criterion_maps_plot_the_criterion(runs, report_params):
    points = report_params.criterion.workspace.points()
    for result, figure in drawn(runs, 'CRITERION'):
        data = result.figure_data[figure]
        np.testing.assert_array_equal(data.points, points)
        for plotted, penalised, worst, index in zip(
                data.torque_bound_nm, data.penalised, data.worst_index, COMPARISONS[figure]):
            row = result.rows[index]
            values = point_values(points, row.xi_full, report_params.mass,
                                  report_params.criterion)
            np.testing.assert_allclose(plotted, values.J_obj, rtol=TIGHT)
            np.testing.assert_array_equal(penalised, values.J_pen > 0)
            assert worst == np.argmin(values.J)
            assert plotted[worst] == pytest.approx(row.tau_max, rel=TIGHT)
        np.testing.assert_allclose(data.change_nm, data.torque_bound_nm[1]
                                   - data.torque_bound_nm[0], rtol=0, atol=TIGHT)


def test_torque_figures_plot_the_inverse_dynamics(runs, report_params):
    config = load_trajectory_config()
    plan = config.plan()
    for result, figure in drawn(runs, 'TORQUES'):
        data = result.figure_data[figure]
        np.testing.assert_allclose(data.stop_times_s, plan.stop_times_s, rtol=0, atol=TIGHT)
        for t_s, tau, norm, index in zip(data.t_s, data.tau_nm, data.tau_norm_nm,
                                         COMPARISONS[figure]):
            samples = sample_trajectory(plan, params_of(report_params, result.rows[index]),
                                        config.rate_hz)
            np.testing.assert_array_equal(t_s, samples.t_s)
            np.testing.assert_allclose(tau, samples.tau_nm, rtol=0, atol=1e-9)
            np.testing.assert_allclose(norm, np.linalg.norm(samples.tau_nm, axis=1), rtol=TIGHT)


def test_parameter_figures_plot_the_designs_and_the_grid_box(runs, grid):
    for result, figure in drawn(runs, 'PARAMETERS'):
        data = result.figure_data[figure]
        before, after = (result.rows[index] for index in COMPARISONS[figure])
        assert data.names == grid.names == ('L1', 'L2', 'L3', 'alpha')
        assert data.units == ('m', 'm', 'm', 'rad')
        np.testing.assert_array_equal(data.before, grid.optimised_part(before.xi_full))
        np.testing.assert_array_equal(data.after, grid.optimised_part(after.xi_full))
        np.testing.assert_array_equal(data.lower, grid.lower)
        np.testing.assert_array_equal(data.upper, grid.upper)


def test_arm_figure_draws_each_design_at_the_path_points(report_run, report_params):
    result = report_run['result']
    data = result.figure_data[ReportFigure.ARM]
    plan = load_trajectory_config().plan()
    poses = plan.points[distinct_poses(plan.points)]
    np.testing.assert_array_equal(data.stops, plan.points)
    for geometry, q_active, index in zip(data.geometry, data.q_active, (0, 1, 3)):
        design = Design.from_xi(result.rows[index].xi_full)
        np.testing.assert_allclose(q_active, igm(poses, design).q_active, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(geometry.O3, poses, rtol=0, atol=TIGHT)
        np.testing.assert_allclose(geometry.cut_end, poses, rtol=0, atol=TIGHT)


def test_distinct_poses_skip_points_close_to_one_already_drawn():
    points = np.array([[0.0, 0.0], [0.5, 0.0], [0.55, 0.0], [0.0, 0.1], [0.0, 0.3]])
    assert distinct_poses(points, 0.15) == [0, 1, 4]


def test_arm_geometry_is_the_parallelogram_mechanism(rng):
    design = Design.from_xi([0.62, 0.46, 0.28, 0.15, -0.1])
    q_active = random_configurations(rng, 50)
    arm = figures.arm_geometry(q_active, design)
    # Chain 1 is the DGM; Chain 2 closes on O3.
    np.testing.assert_allclose(arm.O3, dgm(q_active, design), rtol=0, atol=TIGHT)
    np.testing.assert_allclose(arm.cut_end, arm.O3, rtol=0, atol=TIGHT)
    # Link 2 parallel to link 1, link 5 to link 4; link 6 horizontal; link 3 a right
    # isosceles triangle with legs l.
    np.testing.assert_allclose(arm.P - arm.p0, arm.O1 - arm.O0, rtol=0, atol=TIGHT)
    np.testing.assert_allclose(arm.R - arm.Q, arm.O2 - arm.O1, rtol=0, atol=TIGHT)
    np.testing.assert_allclose(arm.O3 - arm.O2, [[-design.L3, 0.0]] * 50, rtol=0, atol=TIGHT)
    legs = [np.linalg.norm(arm.P - arm.O1, axis=1), np.linalg.norm(arm.Q - arm.O1, axis=1)]
    np.testing.assert_allclose(legs, design.l, rtol=TIGHT)
    np.testing.assert_allclose(np.sum((arm.P - arm.O1) * (arm.Q - arm.O1), axis=1), 0.0,
                               atol=TIGHT)
    # The passive joints drive the chain: the angle of link 5 is q1b + q2b + q3b.
    q_passive = passive_joints(q_active, design)
    link5 = arm.R - arm.Q
    np.testing.assert_allclose(np.cos(np.arctan2(link5[:, 1], link5[:, 0])
                                      - q_passive[:, 1:4].sum(axis=1)), 1.0, atol=TIGHT)


def test_arm_figure_refuses_what_it_cannot_draw(tmp_path, report_params):
    workspace = report_params.criterion.workspace
    path = np.array([[-0.5, 0.4], [-0.3, 0.4]])
    with pytest.raises(UnreachableError, match=r'pose at \[-2.0, 0.0\]'):
        figures.arm_figure([('nominal', report_params.design)], [[-2.0, 0.0]], ['far'],
                           workspace, path, path, tmp_path / 'arm.png', 'arm')
    with pytest.raises(InputError, match='at least one design'):
        figures.arm_figure([], path, ['a', 'b'], workspace, path, path, tmp_path / 'arm.png',
                           'arm')
    assert not (tmp_path / 'arm.png').exists()


def test_a_stop_request_ends_the_report_early(tmp_path, report_params):
    config, trajectory = load_optimise_config(), load_trajectory_config()
    result = write_report(tmp_path / 'now', report_params, config, trajectory,
                          should_stop=lambda: True)
    assert result.cancelled and result.markdown is None and not result.figures
    assert [row.label for row in result.rows] == ['nominal']
    assert not (tmp_path / 'now' / 'report.md').exists()
    # Stop once the grid search is done: the grid optimum is kept, nothing drawn.
    seen = []
    result = write_report(tmp_path / 'later', report_params, config, trajectory,
                          on_progress=lambda progress: seen.append(progress.step),
                          should_stop=lambda: ReportStep.NELDER_MEAD in seen)
    assert result.cancelled
    assert [row.label for row in result.rows] == ['nominal', 'grid optimum']
    assert not list((tmp_path / 'later').iterdir())


def test_report_into_a_file_exits_2(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('', encoding='utf-8')
    code = main(['report', '--out', str(blocker / 'sub')])
    out, err = capsys.readouterr()
    assert code == 2 and out == '' and 'cannot create the output directory' in err
