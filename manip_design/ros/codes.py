"""Result codes, and the one mapping from what went wrong to the code a node answers with.

Every node answers through `answer`: the core's precise exceptions become typed codes, a
fault becomes INTERNAL_ERROR, and a SUCCESS answer is checked to hold finite numbers only,
so that nothing reaches the executor and no client ever reads NaN or inf as a result.
Messages are short: they quote at most a prefix of any bad input.
"""

import enum
import math
from typing import Any, Callable, Dict, Iterator, Optional, Tuple

from ..errors import (AngleLimitError, ClusterError, ManipDesignError, SingularityError,
                      UnreachableError)

# A message quotes at most this much of anything a client sent.
MAX_MESSAGE_CHARS = 300
ELLIPSIS = '...'

# A response or result message of any interface: each has `code` and `message`.
Response = Any


class ResultCode(enum.IntEnum):
    """Result codes: the same values as the constants of every interface file."""

    SUCCESS = 0
    INVALID_INPUT = 1
    UNREACHABLE = 2
    INVALID_DESIGN = 3
    INVALID_GRID = 4
    CANCELED = 5
    BUSY = 6
    OUTSIDE_LIMITS = 7
    SINGULAR = 8
    CLUSTER_UNAVAILABLE = 9
    LIMIT_REACHED = 10
    NOT_ACTIVE = 11
    INTERNAL_ERROR = 255


def shorten(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """Return `text` cut to `limit` characters, an ellipsis marking the cut."""
    return text if len(text) <= limit else text[:limit - len(ELLIPSIS)] + ELLIPSIS


class RequestError(Exception):
    """A request the core cannot serve, with the code and the (short) message to answer.

    Attributes
    ----------
    code : ResultCode
    segment : int
        The segment of a planned path that fails (PlanTrajectory), counted from 1; 0: none.
    """

    def __init__(self, code: int, message: str, segment: int = 0) -> None:
        # Every argument in args, so that a copy rebuilds it (the message shortened once).
        super().__init__(code, shorten(message), segment)
        self.code = ResultCode(code)
        self.segment = segment

    def __str__(self) -> str:
        return str(self.args[1])


def request_error(error: BaseException,
                  default: ResultCode = ResultCode.INVALID_INPUT) -> RequestError:
    """Return the RequestError to answer for `error`, raised while serving a request.

    Parameters
    ----------
    error : Exception
        A RequestError (kept), an error of the core (its own code: UNREACHABLE,
        OUTSIDE_LIMITS, SINGULAR, else `default`), an arithmetic error of finite but absurd
        input (INVALID_INPUT), or anything else: a fault (INTERNAL_ERROR).
    default : ResultCode
        The code of the core's other errors in this context (INVALID_DESIGN where the
        request's design was being built, for example).
    """
    if isinstance(error, RequestError):
        return error
    if isinstance(error, UnreachableError):
        return RequestError(ResultCode.UNREACHABLE, str(error))
    if isinstance(error, AngleLimitError):
        return RequestError(ResultCode.OUTSIDE_LIMITS, str(error))
    if isinstance(error, SingularityError):
        return RequestError(ResultCode.SINGULAR, str(error))
    if isinstance(error, ClusterError):
        return RequestError(ResultCode.CLUSTER_UNAVAILABLE, str(error))
    if isinstance(error, ManipDesignError):
        return RequestError(default, str(error))
    if isinstance(error, ArithmeticError):
        return RequestError(ResultCode.INVALID_INPUT,
                            f'a value is too large to compute with ({error})')
    return RequestError(ResultCode.INTERNAL_ERROR, f'internal error: {error!r}')


def guard(code: ResultCode, convert: Callable[..., Any], *args: Any) -> Any:
    """Return convert(*args); an error of the core becomes RequestError(code, its message)."""
    try:
        return convert(*args)
    except ManipDesignError as error:
        raise RequestError(code, str(error)) from None


def fail(response: Response, error: RequestError) -> Response:
    """Fill `response` (any response or result) with the code and message of `error`.

    A response with a `segment` field (PlanTrajectory) gets the segment the error names.
    """
    response.code = int(error.code)
    response.message = str(error)
    if hasattr(response, 'segment'):
        response.segment = error.segment
    return response


FLOAT_TYPES = ('double', 'float')
SCALAR, NUMBERS, MESSAGE, MESSAGES = range(4)


_NUMBER_FIELDS: Dict[Any, Tuple[Tuple[str, int], ...]] = {}


def settle_goal(goal_handle: Any, code: ResultCode) -> None:
    """Give an action goal the terminal status of its result code.

    SUCCESS succeeds; CANCELED is canceled only if its client asked for it (a goal cut short
    by the node, a stop or a limit, is aborted); every other code aborts.
    """
    if code is ResultCode.SUCCESS:
        goal_handle.succeed()
    elif code is ResultCode.CANCELED and goal_handle.is_cancel_requested:
        goal_handle.canceled()
    else:
        goal_handle.abort()


def _number_fields(message_type: Any) -> Tuple[Tuple[str, int], ...]:
    """Return (field, kind) of every field of `message_type` that holds floats, once per type.

    Kinds: SCALAR a float, NUMBERS an array or sequence of floats, MESSAGE a message,
    MESSAGES an array or sequence of messages; fields of other types hold no float.
    """
    known = _NUMBER_FIELDS.get(message_type)
    if known is not None:
        return known
    fields = []
    for name, type_text in message_type.get_fields_and_field_types().items():
        sequence = type_text.startswith('sequence<') or type_text.endswith(']')
        element = type_text.removeprefix('sequence<').split('[')[0].split(',')[0].rstrip('>')
        if element in FLOAT_TYPES:
            fields.append((name, NUMBERS if sequence else SCALAR))
        elif '/' in element:
            fields.append((name, MESSAGES if sequence else MESSAGE))
    # One assignment: threads that race here store the same tuple.
    _NUMBER_FIELDS[message_type] = tuple(fields)
    return _NUMBER_FIELDS[message_type]


def non_finite_fields(message: Any, path: str = '') -> Iterator[Tuple[str, float]]:
    """Yield (field path, value) of every float in `message` that is NaN or infinite."""
    for name, kind in _number_fields(type(message)):
        value = getattr(message, name)
        where = f'{path}.{name}' if path else name
        if kind == SCALAR:
            if not math.isfinite(value):
                yield where, value
        elif kind == NUMBERS:
            # numpy arrays (fixed sizes) and array.array (sequences) both have tolist(),
            # and plain floats are the quickest to check.
            items = value.tolist() if hasattr(value, 'tolist') else value
            if not all(map(math.isfinite, items)):
                yield from ((f'{where}[{index}]', float(item)) for index, item in
                            enumerate(items) if not math.isfinite(item))
        elif kind == MESSAGE:
            yield from non_finite_fields(value, where)
        else:
            for index, item in enumerate(value):
                yield from non_finite_fields(item, f'{where}[{index}]')


def require_finite(response: Response) -> Response:
    """Return `response`; raise RequestError if it says SUCCESS but holds NaN or inf.

    The last guarantee before an answer leaves the node: the request checks should have
    refused whatever makes a result overflow, and this names the field if one did not.
    """
    if response.code != ResultCode.SUCCESS:
        return response
    for field, value in non_finite_fields(response):
        raise RequestError(ResultCode.INVALID_INPUT,
                           f'the result is not finite ({field} = {value}): an input is too '
                           'large for the model')
    return response


def answer(response: Response, compute: Callable[[], Response], logger: Any, label: str,
           on_failure: Optional[Callable[[str, RequestError], None]] = None) -> Response:
    """Return compute(), checked finite, or `response` filled with the code of what failed.

    Parameters
    ----------
    response : a response or result message
        Filled with the code and message if compute() raises.
    compute : callable() -> response
    logger : rclpy logger
        A refusal is logged as a warning, a fault as an error.
    label : str
        What is being answered ('solve_igm', 'goal 1b4e...'), for the log.
    on_failure : callable(label, RequestError), optional
        Told of every failure (the node's health).
    """
    try:
        return require_finite(compute())
    except Exception as error:  # a bug must not take the node down
        failure = request_error(error)
        # rclpy's logger keys each call site to one severity: two sites.
        if failure.code is ResultCode.INTERNAL_ERROR:
            logger.error(f'{label}: {failure}')
        else:
            logger.warning(f'{label}: {failure}')
        if on_failure is not None:
            on_failure(label, failure)
        return fail(response, failure)
