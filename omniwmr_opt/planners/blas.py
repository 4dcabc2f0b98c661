"""One BLAS thread in a process that runs IPOPT: the parallelism is the processes' (the starts, a study's points).

CasADi's wheels link their own OpenBLAS, which MUMPS calls for its dense frontal matrices. OpenBLAS starts
one thread per core in every process and splits a large enough front over them, and its threads wait for
work by spinning, in system calls. With the command's processes already on every core (the starts in
parallel), those threads only take cores from the other starts: on the 10 m seam a solve spent nearly half
its time in the kernel (docs/decisions/0033-one-blas-thread-compile-in-the-command.md). One thread computes the same numbers
(each entry of a product is summed in the same order whatever the threads; the same iterates to the bit,
``tests/test_blas_threads.py``).

:func:`one_blas_thread` sets it once per process, unless ``$OPENBLAS_NUM_THREADS`` says otherwise (the user's
choice, which OpenBLAS read when it was loaded; so do ``$GOTO_NUM_THREADS`` and ``$OMP_NUM_THREADS``).
"""

from __future__ import annotations

import ctypes
import functools
import os
import re
from pathlib import Path

THREADS_ENV = "OPENBLAS_NUM_THREADS"
USER_ENV = (THREADS_ENV, "GOTO_NUM_THREADS", "OMP_NUM_THREADS")  # what OpenBLAS reads, in its order


def casadi_openblas() -> ctypes.CDLL | None:
    """CasADi's OpenBLAS, the copy loaded in this process (None where CasADi ships none, or it does not
    load). The wheel ships it under several names (``.so``, ``.so.0``, ...) that are separate files, and
    opening another file than the one loaded would load a second copy; the plugins load it by its soname
    (``.so.0``) when they first need it."""
    import casadi

    folder = Path(casadi.__file__).parent
    mapped = _mapped_paths()
    # the copy already loaded first (where the system says), then the soname's (name.so.N: what a plugin
    # loaded later asks for, and is handed)
    candidates = sorted((lib for lib in folder.glob("*openblas*") if lib.suffix not in (".la", ".a")),
                        key=lambda lib: (str(lib) not in mapped, re.fullmatch(r".*\.so\.\d+", lib.name) is None, lib.name))
    for lib in candidates:
        try:
            found = ctypes.CDLL(str(lib))
            found.openblas_set_num_threads  # noqa: B018 -- an OpenBLAS, not another library of that name
        except (OSError, AttributeError):
            continue
        return found
    return None


def _mapped_paths() -> set[str]:
    """The files mapped into this process (Linux's /proc/self/maps; empty elsewhere)."""
    try:
        with open("/proc/self/maps") as maps:
            return {fields[5].strip() for fields in (line.split(None, 5) for line in maps) if len(fields) == 6}
    except OSError:
        return set()


@functools.cache
def one_blas_thread() -> int | None:
    """Have CasADi's OpenBLAS compute on the calling thread alone; returns its number of threads after
    (1, or the user's ``$OPENBLAS_NUM_THREADS``), None where there is no such library."""
    lib = casadi_openblas()
    if lib is None:
        return None
    lib.openblas_get_num_threads.restype = ctypes.c_int
    if any(os.environ.get(name, "").strip() for name in USER_ENV):
        return lib.openblas_get_num_threads()  # the user's setting, already applied by OpenBLAS at its start
    lib.openblas_set_num_threads.argtypes = (ctypes.c_int,)
    lib.openblas_set_num_threads(1)
    return lib.openblas_get_num_threads()


__all__ = ["THREADS_ENV", "USER_ENV", "casadi_openblas", "one_blas_thread"]
