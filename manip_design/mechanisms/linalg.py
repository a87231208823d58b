"""Small dense linear systems solved for many configurations at once, batch axis last.

The generic solver solves the same few-by-few system (loop closure, J_PA, the IGM) at every
(design, point) pair. numpy's batched `linalg.solve` pays a LAPACK call per system;
Gaussian elimination with partial pivoting written over the batch axis costs a few dozen
array operations whatever the batch size, each over contiguous memory. A singular system
gives inf or NaN in its column of the result, never an exception: the caller flags it.
"""

from __future__ import annotations

import numpy as np


def solve(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Return x with matrix x = rhs for every batch column.

    Parameters
    ----------
    matrix : ndarray, shape (n, n, N)
    rhs : ndarray, shape (n, N) or (n, k, N)

    Returns
    -------
    ndarray, the shape of `rhs`
    """
    vector = rhs.ndim == 2
    if matrix.shape[0] == 2:
        return _solve_2x2(matrix, rhs if vector else rhs)
    a = np.array(matrix, dtype=float)
    b = np.array(rhs[:, None, :] if vector else rhs, dtype=float)
    n, batch = a.shape[0], a.shape[-1]
    columns = np.arange(batch)
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        for k in range(n - 1):
            pivot = k + np.argmax(np.abs(a[k:, k, :]), axis=0)
            if np.any(pivot != k):
                _swap(a, k, pivot, columns)
                _swap(b, k, pivot, columns)
            factor = a[k + 1:, k, :] / a[k, k, :]
            a[k + 1:, k:, :] -= factor[:, None, :] * a[k, k:, :][None]
            b[k + 1:] -= factor[:, None, :] * b[k][None]
        x = np.empty_like(b)
        for k in range(n - 1, -1, -1):
            total = b[k] - np.einsum('j...,j...->...', a[k, k + 1:, None, :], x[k + 1:])
            x[k] = total / a[k, k, :]
    return x[:, 0, :] if vector else x


def _solve_2x2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # Cramer's rule: a few array operations instead of a pivoted elimination.
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        if b.ndim == 3:
            det = det[None]
        return np.stack([(a[1, 1] * b[0] - a[0, 1] * b[1]) / det,
                         (a[0, 0] * b[1] - a[1, 0] * b[0]) / det])


def _swap(array: np.ndarray, row: int, pivot: np.ndarray, columns: np.ndarray) -> None:
    pivoted = array[pivot, :, columns].T.copy()
    current = array[row].copy()
    array[pivot, :, columns] = current.T
    array[row] = pivoted
