"""Result codes, the error-to-code mapping and the finite-answer guard, without rclpy.init()."""

import ast
import copy
import math
import pickle

import pytest
from test_typing import missing_annotations, PACKAGE_DIR, public_functions

from manip_design.errors import (
    AngleLimitError, AssemblyError, InputError, ParameterError, SegmentUnreachableError,
    SingularityError, UnreachableError)
from manip_design.msg import CriterionPoint
from manip_design.ros import codes
from manip_design.ros.codes import RequestError, ResultCode
from manip_design.srv import EvaluateDesign, SolveIDM

# Checked by mypy in scripts/test.sh too.
# conversions is a package, one module per message family.
TYPED_MODULES = ('codes', 'conversions', 'health', 'names', 'parameters')


@pytest.mark.parametrize('error, code', [
    (UnreachableError('far'), ResultCode.UNREACHABLE),
    (SingularityError('stretched'), ResultCode.SINGULAR),
    (InputError('shape'), ResultCode.INVALID_INPUT),
    (AssemblyError('alpha'), ResultCode.INVALID_INPUT),
    (OverflowError('math range error'), ResultCode.INVALID_INPUT),
    (ZeroDivisionError('float division by zero'), ResultCode.INVALID_INPUT),
    (KeyError('bug'), ResultCode.INTERNAL_ERROR),
    (RequestError(ResultCode.BUSY, 'busy'), ResultCode.BUSY),
])
def test_one_mapping_from_errors_to_codes(error, code):
    assert codes.request_error(error).code is code


def test_the_default_code_of_the_cores_other_errors():
    error = codes.request_error(ParameterError('L3'), ResultCode.INVALID_DESIGN)
    assert error.code is ResultCode.INVALID_DESIGN and str(error) == 'L3'


def test_messages_are_short():
    error = RequestError(ResultCode.INVALID_INPUT, 'got ' + 'x' * 10_000)
    assert len(str(error)) == codes.MAX_MESSAGE_CHARS
    assert str(error).endswith('...')


@pytest.mark.parametrize('error', [
    RequestError(ResultCode.OUTSIDE_LIMITS, 'segment 3 leaves the limits', segment=3),
    AngleLimitError('segment 2 leaves the angle limits', 2),
    SegmentUnreachableError('segment 1 leaves the reach', 1)])
def test_errors_with_fields_survive_a_copy_and_a_pickle(error):
    # A Dask worker's error reaches the node pickled; a copy must keep every field too.
    for rebuilt in (copy.copy(error), pickle.loads(pickle.dumps(error))):
        assert type(rebuilt) is type(error) and str(rebuilt) == str(error)
        assert rebuilt.segment == error.segment
        assert getattr(rebuilt, 'code', None) == getattr(error, 'code', None)


def test_a_success_with_a_non_finite_number_is_refused():
    response = SolveIDM.Response(tau=[1.0, 2.0])
    assert codes.require_finite(response) is response
    response.gravity = [0.0, math.inf]
    with pytest.raises(RequestError, match=r'gravity\[1\] = inf') as caught:
        codes.require_finite(response)
    assert caught.value.code is ResultCode.INVALID_INPUT
    # Not a success: the fields hold what was computed, and the code says it failed.
    response.code = ResultCode.UNREACHABLE
    assert codes.require_finite(response) is response


def test_the_guard_looks_into_nested_messages():
    response = EvaluateDesign.Response(points=[CriterionPoint(), CriterionPoint(torque=math.nan)])
    assert [field for field, _ in codes.non_finite_fields(response)] == ['points[1].torque']


class Logger:
    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(('warning', text))

    def error(self, text):
        self.lines.append(('error', text))


def test_answer_logs_and_reports_each_failure():
    logger, failures = Logger(), []

    def broken():
        raise RuntimeError('a fault')

    response = codes.answer(SolveIDM.Response(), broken, logger, 'solve_idm',
                            lambda label, error: failures.append((label, error.code)))
    assert response.code == ResultCode.INTERNAL_ERROR
    assert logger.lines == [('error', "solve_idm: internal error: RuntimeError('a fault')")]
    assert failures == [('solve_idm', ResultCode.INTERNAL_ERROR)]
    good = codes.answer(SolveIDM.Response(), lambda: SolveIDM.Response(tau=[1.0, 2.0]),
                        logger, 'solve_idm')
    assert good.code == ResultCode.SUCCESS and len(logger.lines) == 1


def test_the_typed_modules_of_the_ros_layer_are_annotated():
    offenders = []
    for name in TYPED_MODULES:
        package = PACKAGE_DIR / 'ros' / name
        paths = sorted(package.glob('*.py')) if package.is_dir() else [package.with_suffix('.py')]
        assert paths, name
        for path in paths:
            where = path.relative_to(PACKAGE_DIR).as_posix()
            for function, node in public_functions(ast.parse(path.read_text(encoding='utf-8'))):
                missing = missing_annotations(node)
                if missing and not function.startswith('_'):
                    offenders.append(f'{where}:{node.lineno} {function}: {", ".join(missing)}')
    assert not offenders, '\n'.join(offenders)
