"""Compiled questions about a list of grid cells, asked after every scan (where numpy's fancy indexing
over 3 × 3 neighbourhoods costs more than the scan itself)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _borders(data, state, r, c):  # pragma: no cover - compiled
    height, width = data.shape
    for dr in range(-1, 2):
        for dc in range(-1, 2):
            rr = min(max(r + dr, 0), height - 1)
            cc = min(max(c + dc, 0), width - 1)
            if data[rr, cc] == state:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def _any_bordering(data, cells, state):  # pragma: no cover - compiled
    for i in range(cells.shape[0]):
        if _borders(data, state, cells[i, 0], cells[i, 1]):
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _which_bordering(data, cells, state):  # pragma: no cover - compiled
    out = np.zeros(cells.shape[0], dtype=np.bool_)
    for i in range(cells.shape[0]):
        out[i] = _borders(data, state, cells[i, 0], cells[i, 1])
    return out


@numba.njit(cache=True, nogil=True)
def _any_in_state(data, cells, state):  # pragma: no cover - compiled
    for i in range(cells.shape[0]):
        if data[cells[i, 0], cells[i, 1]] == state:
            return True
    return False


def any_bordering(data: np.ndarray, cells: np.ndarray, state: int) -> bool:
    """Whether any of ``cells`` ((n, 2) row, col) has a cell in ``state`` in its 3 × 3 neighbourhood
    (itself included; the grid's edge repeats its border cells)."""
    return bool(_any_bordering(data, np.asarray(cells, dtype=np.int64).reshape(-1, 2), data.dtype.type(state)))


def which_bordering(data: np.ndarray, cells: np.ndarray, state: int) -> np.ndarray:
    """Per cell of ``cells``, whether its 3 × 3 neighbourhood holds a cell in ``state`` (as ``any_bordering``)."""
    return _which_bordering(data, np.asarray(cells, dtype=np.int64).reshape(-1, 2), data.dtype.type(state))


def any_in_state(data: np.ndarray, cells: np.ndarray, state: int) -> bool:
    """Whether any of ``cells`` ((n, 2) row, col) is itself in ``state``."""
    return bool(_any_in_state(data, np.asarray(cells, dtype=np.int64).reshape(-1, 2), data.dtype.type(state)))
