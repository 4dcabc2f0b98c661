"""Worker processes for independent solves (the starts of a multi-start, a study's tasks): a process pool
in the *spawn* context — CasADi and IPOPT hold state that must not be forked from a parent that has used
them. Each worker builds (or loads from the on-disk cache) what it needs. And :func:`beside`: one task (a
figure to render) in a forked child while this process goes on."""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import Future, ProcessPoolExecutor


def worker_count(workers: int | None) -> int:
    """``workers``, or all cores for None."""
    return workers or os.cpu_count() or 1


def process_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """A spawn-context pool of ``workers`` processes (None: all cores)."""
    return ProcessPoolExecutor(worker_count(workers), mp_context=multiprocessing.get_context("spawn"))


def beside(fn, *args) -> Future:
    """``fn(*args)`` run beside this process, as a Future: in a forked child where the system forks (Linux),
    which starts with this process's modules loaded, so it pays no imports (``fn`` must not use CasADi or
    IPOPT there: hand it plain data, e.g. figures to render); elsewhere inline, when its result is asked."""
    if not sys.platform.startswith("linux"):
        return _Deferred(fn, args)
    pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
    future = pool.submit(fn, *args)
    pool.shutdown(wait=False)  # the child exits once its one task is done
    return future


class _Deferred(Future):
    """A Future computed in this process when its result is first asked for."""

    def __init__(self, fn, args):
        super().__init__()
        self._call = (fn, args)

    def result(self, timeout=None):
        if self._call is not None:
            fn, args = self._call
            self._call = None
            try:
                self.set_result(fn(*args))
            except BaseException as exc:
                self.set_exception(exc)
        return super().result(timeout)
