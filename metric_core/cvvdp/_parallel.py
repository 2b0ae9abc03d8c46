"""Threads for the JOD model's large arrays (NumPy and SciPy release the GIL in their loops).

The work is split the same way whatever the number of threads (fixed row strips, partial sums
added in strip order), so a result does not depend on :data:`WORKERS`.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

#: Threads; the model runs between render passes, so it may use every core.
WORKERS = os.cpu_count() or 1


@lru_cache(maxsize=1)
def _pool() -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=WORKERS, thread_name_prefix="jod")


def run_all(fn, items) -> list:
    """``[fn(x) for x in items]``, on the threads when there is more than one item.

    Tasks must not call :func:`run_all` themselves (the pool is shared and bounded).
    """
    items = list(items)
    if WORKERS <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    return list(_pool().map(fn, items))


def strips(n_rows: int, rows_per_strip: int) -> list:
    """``[(start, stop), ...]`` covering ``range(n_rows)`` in strips of ``rows_per_strip``."""
    return [(a, min(a + rows_per_strip, n_rows)) for a in range(0, n_rows, rows_per_strip)]
