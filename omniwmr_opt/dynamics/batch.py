"""Evaluate a CasADi function over many samples fast: one mapped call, compiled code, zero-copy I/O.

A Python-level CasADi call costs tens of µs and converting numpy arrays to ``DM`` about 0.1 µs per
number, more than the dynamics themselves. So we (1) map the function over all samples in one call,
(2) JIT-compile it with the system C compiler when one is there (falling back to CasADi's virtual
machine), and (3) hand numpy buffers straight to CasADi: a C-ordered (N, k) array is exactly the
column-major (k, N) matrix a mapped function reads, so nothing is copied.
"""

from __future__ import annotations

import shutil
import warnings
from functools import lru_cache

import casadi as ca
import numpy as np

JIT_OPTIONS = {"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O3"], "verbose": False}}


def compiler_available() -> bool:
    """True when a C compiler for CasADi's JIT is on the PATH."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


@lru_cache(maxsize=64)
def jit_compiled(f: ca.Function) -> ca.Function:
    """``f`` JIT-compiled to native code (same inputs/outputs); ``f`` itself if compiling fails."""
    if not compiler_available():
        return f
    sym = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    try:
        return ca.Function(f.name() + "_jit", sym, f(*sym), f.name_in(), f.name_out(), JIT_OPTIONS)
    except RuntimeError as exc:  # no working compiler: the VM gives the same numbers, slower
        warnings.warn(f"JIT compilation of {f.name()} failed, using CasADi's VM ({exc})", RuntimeWarning)
        return f


@lru_cache(maxsize=128)
def _mapped(f: ca.Function, n: int, threads: int) -> ca.Function:
    return f.map(n, "thread", threads) if threads > 1 else f.map(n)


def batch_call(f: ca.Function, *args, compiled: bool = True, threads: int = 1) -> list[np.ndarray]:
    """Evaluate ``f`` on N samples: each argument is (N, k) (one row per sample) or (k,) (shared).

    All inputs and outputs of ``f`` must be column vectors. Returns one (N, k_out) array per output.
    """
    g = jit_compiled(f) if compiled else f
    arrays = [np.atleast_2d(np.asarray(a, dtype=float)) for a in args]
    if len(arrays) != g.n_in():
        raise ValueError(f"{f.name()} takes {g.n_in()} inputs, got {len(arrays)}")
    n = max(len(a) for a in arrays)
    inputs = []
    for i, a in enumerate(arrays):
        if a.shape[1] != g.size1_in(i):
            raise ValueError(f"{f.name()} input {g.name_in(i)} needs {g.size1_in(i)} columns, got {a.shape[1]}")
        inputs.append(np.ascontiguousarray(np.broadcast_to(a, (n, a.shape[1]))))
    mapped = _mapped(g, n, threads)
    outputs = [np.zeros((n, mapped.size1_out(i))) for i in range(mapped.n_out())]
    buf, evaluate = mapped.buffer()
    for i, a in enumerate(inputs):
        buf.set_arg(i, memoryview(a))
    for i, o in enumerate(outputs):
        buf.set_res(i, memoryview(o))
    evaluate()
    return outputs
