"""Checks of inputs at the edge of the core: arrays, numbers, choices."""

import math
import numbers

import numpy as np

from .errors import InputError, ParameterError


def as_vectors(name, value, size):
    """Return `value` as a float array of shape (..., size), all finite.

    Parameters
    ----------
    name : str
        Name used in the error message.
    value : array-like
        The input.
    size : int
        Required length of the last axis.

    Raises
    ------
    InputError
        If `value` is not numeric, its last axis is not `size` long, or it is not finite.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f'{name} must be numeric, got {value!r}') from None
    if array.ndim == 0 or array.shape[-1] != size:
        raise InputError(f'{name} must have shape (..., {size}), got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise InputError(f'{name} must be finite, got {array.tolist()}')
    return array


def finite_number(name, value):
    """Return `value` as a float; raise ParameterError naming it unless a finite number."""
    if isinstance(value, bool):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f'{name} must be a number, got {value!r}') from None
    if not math.isfinite(number):
        raise ParameterError(f'{name} must be finite, got {number}')
    return number


def positive_number(name, value):
    """Return `value` as a float; raise ParameterError unless finite and positive."""
    number = finite_number(name, value)
    if number <= 0.0:
        raise ParameterError(f'{name} must be positive, got {number}')
    return number


def non_negative_number(name, value):
    """Return `value` as a float; raise ParameterError unless finite and not negative."""
    number = finite_number(name, value)
    if number < 0.0:
        raise ParameterError(f'{name} must not be negative, got {number}')
    return number


def whole_number(name, value, minimum=0):
    """Return `value` as an int; raise ParameterError unless a whole number >= minimum."""
    integral = isinstance(value, numbers.Integral) or (
        isinstance(value, float) and value.is_integer())
    if isinstance(value, bool) or not integral:
        raise ParameterError(f'{name} must be a whole number, got {value!r}')
    if int(value) < minimum:
        raise ParameterError(f'{name} must be at least {minimum}, got {int(value)}')
    return int(value)


def parse_choice(name, value, choices):
    """Return the member of the enum `choices` whose value is `value`.

    Raises
    ------
    ParameterError
        Naming the valid values, if none matches.
    """
    try:
        return choices(value)
    except ValueError:
        names = ', '.join(member.value for member in choices)
        raise ParameterError(f'{name} must be one of {names}, got {value!r}') from None
