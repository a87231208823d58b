"""Checks of array inputs at the edge of the core."""

import numpy as np

from .errors import InputError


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
