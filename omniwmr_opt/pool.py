"""Worker processes for independent solves (the starts of a multi-start, a study's tasks): a process pool
in the *spawn* context — CasADi and IPOPT hold state that must not be forked from a parent that has used
them. Each worker builds (or loads from the on-disk cache) what it needs. A command that will need a pool
can :func:`prestart` it, so that the workers' start-up and imports run while the command does its own
first steps, and hand it to the solve that needs it (:func:`started_pool`); started before CasADi is
loaded, on Linux, its workers are forked (no interpreter start-up, nothing imported twice). And :func:`beside`: one
task (a figure to render) in a forked child while this process goes on; :func:`split_beside`: a list of
them, half there and half here. :func:`while_waiting`: work for this process to do while it waits for its
workers (:func:`waiting`)."""

from __future__ import annotations

import atexit
import contextlib
import gc
import importlib
import multiprocessing
import os
import sys
import threading
from concurrent.futures import Future, ProcessPoolExecutor


def worker_count(workers: int | None) -> int:
    """``workers``, or all cores for None."""
    return workers or os.cpu_count() or 1


def process_pool(workers: int | None = None, start_method: str = "spawn") -> ProcessPoolExecutor:
    """A pool of ``workers`` processes (None: all cores), started by ``start_method`` ("spawn", or "fork"
    where nothing forked is unsafe to fork: :func:`fork_safe`), each exiting without the collector's passes
    over its heap (:func:`_exit_uncollected`)."""
    return ProcessPoolExecutor(worker_count(workers), mp_context=multiprocessing.get_context(start_method),
                               initializer=_exit_uncollected)


def fork_safe() -> bool:
    """Whether this process may fork its workers: on Linux (elsewhere a fork may copy a runtime that does
    not survive it), before CasADi is loaded (what IPOPT and CasADi set up must not be copied) and with no
    thread of this interpreter's own running (a fork copies only the calling one). Threads of a library's own
    (numpy's OpenBLAS) it cannot see; OpenBLAS shuts its down across a fork."""
    return sys.platform.startswith("linux") and "casadi" not in sys.modules and threading.active_count() == 1


def _exit_uncollected() -> None:
    """In a worker: freeze the collector at exit. A spawned process ends with a full interpreter shutdown,
    whose collections over a solver's heap took ~0.1 s that the pool's shutdown waited for; the objects
    left then need no collecting (docs/decisions/0032-evaluation-compiled-when-it-pays.md)."""
    atexit.register(gc.freeze)


_prestarted: dict[int, ProcessPoolExecutor] = {}  # pools started ahead, by size, until a solve takes one


def prestart(workers: int, *modules: str) -> None:
    """Start a pool of ``workers`` processes now, each importing ``modules`` (e.g. the module of the function
    it will run), for the next :func:`started_pool` of that size to take: forked where :func:`fork_safe`
    (a command's first step), else spawned. Nothing for ``workers`` < 1."""
    if workers < 1 or workers in _prestarted:
        return
    pool = process_pool(workers, "fork" if fork_safe() else "spawn")
    _once_per_process(pool, workers, _import, modules)
    _prestarted[workers] = pool


def on_prestarted(fn, *args) -> int:
    """Submit ``fn(*args)`` to every pool :func:`prestart` started, once per process, for its workers to do
    before the tasks a solve gives them (e.g. build what the tasks will need, while this process does its
    own first steps). Best effort: a process may take two (the pool hands tasks to whichever is free), and an
    error stays in the task's result, which nobody asks for. Returns how many were submitted."""
    for size, pool in _prestarted.items():
        _once_per_process(pool, size, fn, *args)
    return sum(_prestarted)


def _once_per_process(pool: ProcessPoolExecutor, size: int, fn, *args) -> None:
    """``fn(*args)`` submitted ``size`` times to a pool of ``size`` processes: one each while they start (the
    executor spawns a process per waiting task), whichever is free once they run."""
    for _ in range(size):
        pool.submit(fn, *args)


def started_pool(workers: int) -> ProcessPoolExecutor:
    """The smallest pool :func:`prestart` started with at least ``workers`` processes (handed over once: the
    caller owns it and shuts it down; it keeps ``workers`` of them busy at most), else a new one. A
    command prestarts one worker per core but one, before it knows how many starts the screen leaves."""
    size = min((n for n in _prestarted if n >= workers), default=None)
    return _prestarted.pop(size) if size is not None else process_pool(workers)


def _import(modules: tuple[str, ...]) -> None:
    for name in modules:
        importlib.import_module(name)


def _release_prestarted() -> None:
    """Shut down the pools started ahead that no solve took (a fork must not copy their threads)."""
    while _prestarted:
        _prestarted.popitem()[1].shutdown(wait=True, cancel_futures=True)


_idle_work: list = []  # what this process does the next time it waits for its workers (while_waiting)


@contextlib.contextmanager
def while_waiting(fn):
    """Within the block, ``fn()`` runs the first time this process has nothing to do but wait for its workers
    (:func:`waiting`, e.g. for the last starts of a multi-start), if it does. For work it needs later that
    nothing it waits for changes (an import): it may not run at all, so the caller does it again where it
    needs it. Its error is dropped there for the same reason."""
    _idle_work.append(fn)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            _idle_work.remove(fn)


def waiting() -> None:
    """Run, once, the work :func:`while_waiting` left for this process's waits."""
    while _idle_work:
        fn = _idle_work.pop(0)
        with contextlib.suppress(Exception):
            fn()


def beside(fn, *args) -> Future:
    """``fn(*args)`` run beside this process, as a Future: in a forked child where the system forks (Linux),
    which starts with this process's modules loaded, so it pays no imports (``fn`` must not use CasADi or
    IPOPT there: hand it plain data, e.g. figures to render); elsewhere inline, when its result is asked.
    The child is a bare forked process with a pipe for its result: this process runs no helper thread
    meanwhile, so a second child forked beside the first copies none."""
    if not sys.platform.startswith("linux"):
        return _Deferred(fn, args)
    _release_prestarted()
    return _Forked(fn, args)


def split_beside(tasks: list[tuple]) -> list:
    """Every ``fn(*args)`` of ``tasks`` (``(fn, args)`` pairs of independent tasks, figures to render: plain
    data in, as for :func:`beside`), the odd ones in one child beside this process and the even ones here
    meanwhile; their results in the order of ``tasks``. An error here is raised once the child ended (a
    half not started yet is not run); an error there, once this half is done."""
    far = beside(_each, tasks[1::2]) if len(tasks) > 1 else None
    try:
        near = _each(tasks[::2])
    except BaseException:
        # a half computed only when asked for (not Linux) is not run at all; a forked one is waited for, its
        # own error dropped for this one
        if far is not None and not far.cancel():
            with contextlib.suppress(Exception):
                far.result()
        raise
    done = far.result() if far is not None else []
    out = [None] * len(tasks)
    out[::2], out[1::2] = near, done
    return out


def _each(tasks: list[tuple]) -> list:
    return [fn(*args) for fn, args in tasks]


class _Forked(Future):
    """``fn(*args)`` in a forked child, its result (or error) pickled back through a pipe; :meth:`result`
    waits for it. The child never returns into this process's code: it exits at once after sending."""

    def __init__(self, fn, args):
        super().__init__()
        ctx = multiprocessing.get_context("fork")
        self._conn, child_end = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_run_and_send, args=(child_end, fn, args), daemon=True)
        self._process.start()
        child_end.close()

    def cancel(self) -> bool:
        return False  # already running

    def result(self, timeout=None):
        if not self.done():
            try:
                ok, value = self._conn.recv()
            except EOFError:
                ok, value = False, None
            finally:
                self._conn.close()
                self._process.join()
            if not ok and value is None:
                value = RuntimeError(f"the child rendering beside this process exited with code "
                                     f"{self._process.exitcode} before its result")
            self.set_result(value) if ok else self.set_exception(value)
        return super().result(timeout)


def _run_and_send(conn, fn, args) -> None:
    try:
        conn.send((True, fn(*args)))
    except BaseException as exc:  # noqa: BLE001 -- every error goes back to the parent, which raises it
        try:
            conn.send((False, exc))
        except Exception:  # noqa: BLE001 -- an error that does not pickle: its text
            conn.send((False, RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


class _Deferred(Future):
    """A Future computed in this process when its result is first asked for."""

    def __init__(self, fn, args):
        super().__init__()
        self._call = (fn, args)

    def cancel(self) -> bool:
        """Never run it (when its result was not asked for yet)."""
        if self._call is None:
            return False
        self._call = None
        return super().cancel()

    def result(self, timeout=None):
        if self._call is not None:
            fn, args = self._call
            self._call = None
            try:
                self.set_result(fn(*args))
            except BaseException as exc:
                self.set_exception(exc)
        return super().result(timeout)
