"""Checks of inputs at the edge of the core: arrays, numbers, choices."""

from __future__ import annotations

from dataclasses import fields
import enum
import math
import numbers
from typing import Any, TypeVar

import numpy as np

from .errors import InputError, ParameterError


def as_vectors(name: str, value: Any, size: int) -> np.ndarray:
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
    array = numeric_vectors(name, value, size)
    if not np.all(np.isfinite(array)):
        raise InputError(f'{name} must be finite, got {_prefix(array.tolist())}')
    return array


def numeric_vectors(name: str, value: Any, size: int) -> np.ndarray:
    """Return `value` as a float array of shape (..., size), not yet checked to be finite.

    Raises
    ------
    InputError
        If `value` is not numeric or its last axis is not `size` long.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f'{name} must be numeric, got {_prefix(value)}') from None
    if array.ndim == 0 or array.shape[-1] != size:
        raise InputError(f'{name} must have shape (..., {size}), got shape {array.shape}')
    return array


def _prefix(value: Any, limit: int = 60) -> str:
    # Error messages quote at most a short prefix of a bad input.
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + '...'


def finite_number(name: str, value: Any) -> float:
    """Return `value` as a float; raise ParameterError naming it unless a finite number."""
    if isinstance(value, bool):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    try:
        number = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ParameterError(f'{name} must be a number, got {_prefix(value)}') from None
    if not math.isfinite(number):
        raise ParameterError(f'{name} must be finite, got {number}')
    return number


def positive_number(name: str, value: Any) -> float:
    """Return `value` as a float; raise ParameterError unless finite and positive."""
    number = finite_number(name, value)
    if number <= 0.0:
        raise ParameterError(f'{name} must be positive, got {number}')
    return number


def non_negative_number(name: str, value: Any) -> float:
    """Return `value` as a float; raise ParameterError unless finite and not negative."""
    number = finite_number(name, value)
    if number < 0.0:
        raise ParameterError(f'{name} must not be negative, got {number}')
    return number


def whole_number(name: str, value: Any, minimum: int = 0) -> int:
    """Return `value` as an int; raise ParameterError unless a whole number >= minimum."""
    integral = isinstance(value, numbers.Integral) or (
        isinstance(value, float) and value.is_integer())
    if isinstance(value, bool) or not integral:
        raise ParameterError(f'{name} must be a whole number, got {_prefix(value)}')
    if int(value) < minimum:
        raise ParameterError(f'{name} must be at least {minimum}, got {int(value)}')
    return int(value)


ChoiceT = TypeVar('ChoiceT', bound=enum.Enum)


def parse_choice(name: str, value: Any, choices: type[ChoiceT]) -> ChoiceT:
    """Return the member of the enum `choices` whose value is `value`.

    Raises
    ------
    ParameterError
        Naming the valid values, if none matches.
    """
    try:
        return choices(value)
    except (ValueError, TypeError):
        names = ', '.join(str(member.value) for member in choices)
        raise ParameterError(f'{name} must be one of {names}, got {_prefix(value)}') from None


def only_fields(cls: type, mapping: Any, section: str) -> dict[str, Any]:
    """Return a copy of a section's mapping (None: empty), checked for unknown keys."""
    if mapping is None:
        return {}
    if not isinstance(mapping, dict):
        raise ParameterError(f'section {section} must be a mapping')
    names = {f.name for f in fields(cls)}
    unknown = set(map(str, mapping)) - names
    if unknown:
        raise ParameterError(f'unknown key(s) in {section}: {", ".join(sorted(unknown))}')
    return dict(mapping)
