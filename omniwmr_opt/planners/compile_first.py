"""Compile a multi-start's derivatives before its starts, when the starts then end sooner.

A start solves on the functions it began with, so a library compiled beside the starts helps only those
that begin after it is ready, and beside two busy cores it slows them (docs/decisions/0031-background-compile-priority-first.md).
What can pay is to compile *instead of* a start: the command's process compiles its structure's quick
library (:data:`.compiled.QUICK_LIB`, unoptimized C: about three times the VM's speed, compiled in 1-3 s on Linux)
while the other processes solve their first starts on the VM, and every start begun after it uses the
library (the workers adopt it: :meth:`.nlp.CollocationNLP.adopt_library`). The library computes the VM's
numbers to the bit (:mod:`.compiled`), so the plan does not depend on which starts ran compiled: the rule
decides only how long the command takes.

:func:`compile_pays` simulates both schedules (each start taken by the first free process, in order) from
three estimates (:func:`start_estimates`), made from one timed VM evaluation of the Jacobian and the
Hessian: a start's VM time, its time on the quick library, and the compile's. With at most two rounds of
starts (no more than twice as many starts as processes) the library would have to be ready before the
first round ends, which it never is on the shipped problems, so nothing is timed then
(docs/decisions/0033-one-blas-thread-compile-in-the-command.md).
"""

from __future__ import annotations

import multiprocessing
import time
import warnings

import numpy as np

from . import compiled, nlp_cache

# the estimates' constants, measured on the shipped problems and the 10 m seam (decisions 0033, 0036)
ITERATIONS = 40  # IPOPT iterations of a start, assumed (not known before it runs; shipped starts take 17-70)
EVALUATION_SHARE = 0.4  # the Jacobian's and Hessian's evaluations' share of a VM iteration (0.38-0.45)
QUICK_RATIO = 0.35  # the quick library's evaluation time over the VM's (0.29-0.39)
COMPILE_FIXED_S = 1.2  # s: a quick compile's time, estimated as this plus ...
# ... this many VM evaluations (generation, C compiler): with the arrays as binary files, or as string literals
COMPILE_PER_EVALUATION = 13.0 if compiled.ELF else 40.0


def makespan(n_starts: int, processes: int, vm_s: float, quick_s: float, ready_s: float | None = None) -> float:
    """s until the last of ``n_starts`` starts ends, each taken in turn by the first free of ``processes``
    processes: a start taken once the library is ready (``ready_s``; None: never) takes ``quick_s``, one taken
    before it ``vm_s``. With ``ready_s`` the first process compiles until then."""
    free = [0.0] * processes
    if ready_s is not None:
        free[0] = ready_s
    for _ in range(n_starts):
        k = int(np.argmin(free))
        free[k] += quick_s if ready_s is not None and free[k] >= ready_s else vm_s
    return max(free)


def compile_pays(n_starts: int, processes: int, vm_s: float, quick_s: float, compile_s: float) -> bool:
    """Whether the starts end sooner when one process first compiles (``compile_s``) than all on the VM."""
    return makespan(n_starts, processes, vm_s, quick_s, compile_s) < makespan(n_starts, processes, vm_s, quick_s)


def start_estimates(evaluation_s: float) -> tuple[float, float, float]:
    """(a start's VM time, its time on the quick library, the quick compile's time), s, from one VM
    evaluation of the Jacobian and the Hessian (``evaluation_s``)."""
    vm = ITERATIONS * evaluation_s / EVALUATION_SHARE
    quick = vm - ITERATIONS * evaluation_s * (1.0 - QUICK_RATIO)
    return vm, quick, COMPILE_FIXED_S + COMPILE_PER_EVALUATION * evaluation_s


def middle_of_bounds(nlp) -> np.ndarray:
    """The middle of ``nlp``'s variable bounds; 0 where a bound is infinite, clipped into the other."""
    lo, hi = np.asarray(nlp.lbx, float), np.asarray(nlp.ubx, float)
    x = np.clip(0.0, lo, hi)
    both = np.isfinite(lo) & np.isfinite(hi)
    x[both] = 0.5 * (lo[both] + hi[both])
    return x


def evaluation_time(nlp, functions: dict | None = None) -> float:
    """s of one evaluation of ``nlp``'s constraint Jacobian and Lagrangian Hessian (``functions``: another set
    of its functions, e.g. a library's; None: the NLP's own, the VM's before a compile), at the middle of its
    bounds (their cost does not depend on the point)."""
    x = middle_of_bounds(nlp)
    f = nlp.functions if functions is None else functions
    p = np.zeros(f["jac_g"].size1_in(1))
    lam = np.ones(f["hess_lag"].size1_in(3))
    start = time.perf_counter()
    f["jac_g"](x, p)
    f["hess_lag"](x, p, 1.0, lam)
    return time.perf_counter() - start


def compile_first(nlp, n_starts: int, processes: int) -> float | None:
    """Compile ``nlp``'s quick library now, in this process, and switch ``nlp`` to it, when
    :func:`compile_pays` says that ``n_starts`` starts on ``processes`` processes then end sooner (and the
    structure is this process's to compile: :func:`.compiled.compile_target`). Only in a command's (or a
    notebook's) own process: a study's worker has its own compile under way and shares the cores with
    the other workers. Returns the seconds it took, None when it did not compile (a failure included: the
    starts then solve on the VM, as they would have)."""
    if (n_starts <= 2 * processes or compiled.backend_of(nlp.functions) == "compiled" or nlp.cache_key is None
            or multiprocessing.parent_process() is not None):
        return None
    target = compiled.compile_target(nlp.cache_key)
    if target is None:
        return None
    try:
        if not compile_pays(n_starts, processes, *start_estimates(evaluation_time(nlp))):
            return None
        nlp_cache.store_deferred(nlp.cache_key)  # the library goes into the stored entry's folder
        start = time.perf_counter()
        folder, cc = target
        if compiled.compile_entry(folder, cc, nlp.functions, quick=True) and nlp.adopt_library():
            return time.perf_counter() - start
    except Exception as exc:  # noqa: BLE001 -- never the multi-start's failure: its starts solve on the VM
        warnings.warn(f"compiling the derivatives before the starts failed; solving on CasADi's VM ({exc})",
                      RuntimeWarning, stacklevel=2)
    return None


__all__ = ["compile_first", "compile_pays", "evaluation_time", "makespan", "middle_of_bounds", "start_estimates"]
