"""Handing a sweep worker's freed heap back to the operating system between its jobs.

A joblib worker runs job after job in one process. glibc keeps the memory an episode freed (its
per-decision arrays, MLflow's query results) in its arenas, so each later job starts above the
first one's base and a worker's peak grows with the jobs it has run. ``malloc_trim`` returns
those free pages; elsewhere than glibc there is nothing to call and nothing is done.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc


def release_free_heap() -> bool:
    """Collect garbage, then return the C heap's free pages to the OS; False where libc has no ``malloc_trim``."""
    gc.collect()
    name = ctypes.util.find_library("c")
    trim = getattr(ctypes.CDLL(name), "malloc_trim", None) if name else None
    if trim is None:
        return False
    trim(0)
    return True
