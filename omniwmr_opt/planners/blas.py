"""One BLAS thread in a process that runs IPOPT: the parallelism is the processes' (the starts, a study's points).

CasADi's wheels link their own OpenBLAS, which MUMPS calls for its dense frontal matrices. OpenBLAS starts
one thread per core in every process and splits a large enough front over them, and its threads wait for
work by spinning, in system calls. With the command's processes already on every core (the starts in
parallel), those threads only take cores from the other starts: on the 10 m seam a solve spent nearly half
its time in the kernel (docs/decisions/0033-one-blas-thread-compile-in-the-command.md). One thread computes the same numbers
(each entry of a product is summed in the same order whatever the threads; the same iterates to the bit,
``tests/test_blas_threads.py``).

:func:`one_blas_thread` sets it once per process, unless ``$OPENBLAS_NUM_THREADS`` says otherwise (the user's
choice, which OpenBLAS read when it was loaded).
"""

from __future__ import annotations

import ctypes
import functools
import os
from pathlib import Path

THREADS_ENV = "OPENBLAS_NUM_THREADS"


def casadi_openblas() -> ctypes.CDLL | None:
    """CasADi's OpenBLAS, as loaded in this process (None where CasADi ships none, or it does not load)."""
    import casadi

    for lib in sorted(Path(casadi.__file__).parent.glob("*openblas*")):
        if lib.suffix in (".la", ".a"):
            continue
        try:
            found = ctypes.CDLL(str(lib))  # the library already loaded with casadi: the same handle
            found.openblas_set_num_threads  # noqa: B018 -- an OpenBLAS, not another library of that name
        except (OSError, AttributeError):
            continue
        return found
    return None


@functools.cache
def one_blas_thread() -> int | None:
    """Have CasADi's OpenBLAS compute on the calling thread alone; returns its number of threads after
    (1, or the user's ``$OPENBLAS_NUM_THREADS``), None where there is no such library."""
    lib = casadi_openblas()
    if lib is None:
        return None
    lib.openblas_get_num_threads.restype = ctypes.c_int
    if os.environ.get(THREADS_ENV, "").strip():
        return lib.openblas_get_num_threads()  # the user's setting, already applied by OpenBLAS at its start
    lib.openblas_set_num_threads.argtypes = (ctypes.c_int,)
    lib.openblas_set_num_threads(1)
    return lib.openblas_get_num_threads()


__all__ = ["THREADS_ENV", "casadi_openblas", "one_blas_thread"]
