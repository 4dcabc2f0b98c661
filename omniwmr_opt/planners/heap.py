"""The C heap of a process that runs IPOPT: freed memory kept for reuse instead of returned to the system.

MUMPS allocates its factorization's workspace and frees it again at every IPOPT iteration. glibc serves
blocks that large from pages mapped for them alone (``mmap``) and unmaps them when they are freed, so each
iteration faults the whole workspace back in, page by page, zeroed by the kernel: on case 2 at N = 60 about
40 000 page faults per solve and a sixth of its time (docs/decisions/0030-heap-kept-for-reuse.md). With the
heap never mapped apart and never trimmed, the freed blocks stay in the process and the next factorization
reuses them; the arithmetic is untouched (the same iterates to the bit). The cost: the process keeps its
peak heap until it exits.

:func:`keep_freed_memory` does it once per process, on Linux with glibc only (elsewhere the allocators
behave otherwise, and nothing is changed). ``OMNIWMR_OPT_HEAP=system`` (or ``off``) leaves the allocator as
it is.
"""

from __future__ import annotations

import ctypes
import functools
import os
import platform
import warnings

HEAP_ENV = "OMNIWMR_OPT_HEAP"
SYSTEM_VALUES = ("system", "off", "0", "no", "false")  # the allocator left as it is
# mallopt's parameters (glibc's malloc.h)
M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4
NEVER_TRIM = 2**31 - 1  # bytes free at the heap's top before glibc returns them: the largest it takes


@functools.cache
def keep_freed_memory() -> bool:
    """Make this process's C heap keep what is freed (no block mapped apart, the heap never trimmed); True
    when it does (glibc accepted both settings), False where it is left as it is (another C library or
    system, or ``$OMNIWMR_OPT_HEAP`` is one of :data:`SYSTEM_VALUES`)."""
    value = os.environ.get(HEAP_ENV, "").strip().lower()
    if value in SYSTEM_VALUES:
        return False
    if value:
        warnings.warn(f"{HEAP_ENV}={value!r} is not 'system' (or off, 0, no, false); keeping freed memory",
                      RuntimeWarning, stacklevel=2)
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(None)  # the C library this process is linked against
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, NEVER_TRIM))


__all__ = ["HEAP_ENV", "SYSTEM_VALUES", "keep_freed_memory"]
