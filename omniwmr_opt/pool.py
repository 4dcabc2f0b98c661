"""Worker processes for independent solves (the starts of a multi-start, a study's tasks): a process pool
in the *spawn* context — CasADi and IPOPT hold state that must not be forked from a parent that has used
them — and an ordered map over it. Each worker builds (or loads from the on-disk cache) what it needs."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor


def worker_count(workers: int | None) -> int:
    """``workers``, or all cores for None."""
    return workers or os.cpu_count() or 1


def process_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """A spawn-context pool of ``workers`` processes (None: all cores)."""
    return ProcessPoolExecutor(worker_count(workers), mp_context=multiprocessing.get_context("spawn"))


def map_in_processes(fn, items: list, workers: int | None = None) -> list:
    """``[fn(item) for item in items]``, computed in up to ``workers`` processes (``fn`` a module-level
    function, items picklable); in order, whichever finishes first."""
    with process_pool(min(worker_count(workers), len(items))) as pool:
        return list(pool.map(fn, items))
