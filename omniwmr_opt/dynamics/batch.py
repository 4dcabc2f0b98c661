"""Evaluate a CasADi function over many samples fast: one mapped call, compiled code, zero-copy I/O.

A Python-level CasADi call, converting numpy arrays to ``DM`` and the virtual machine's dispatch in
``map`` each cost more than the dynamics themselves (docs/decisions/0017-batch-evaluation.md). So we
(1) JIT-compile, with the system C compiler, a kernel that loops over a fixed chunk of samples in C
(compiled once per function, whatever the batch size), (2) map that kernel over the chunks in one
call, and (3) hand numpy buffers straight to CasADi: a C-ordered (N, k) array is exactly the
column-major (k, N) matrix a mapped function reads, so nothing is copied. Without a compiler, the same
numbers come from CasADi's virtual machine, slower.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
import weakref
from functools import lru_cache

import casadi as ca
import numpy as np

# -march=native is safe: the JIT compiles on the machine that runs the code. -ffp-contract=off: no fused
# multiply-adds, so the kernel gives the VM's numbers to the bit and which of the two evaluates a batch
# changes nothing (tests/test_dynamics_physics.py). The shell compiler works in the current directory
# unless told otherwise, and a killed run would leave its objects there.
JIT_OPTIONS = {"jit": True, "compiler": "shell",
               "jit_options": {"flags": ["-O3", "-march=native", "-ffp-contract=off"], "verbose": False,
                               "directory": tempfile.gettempdir()}}
CHUNK = 256  # samples per compiled kernel call
# samples a function is evaluated at on the VM, in one process, before its kernel is compiled: about as
# much VM time as the compile takes (0.2-0.4 s against ~7 µs a sample of the SCORBOT's coupled dynamics),
# so a process spends at most twice what it would have had it known its batches beforehand
# (docs/decisions/0032-evaluation-compiled-when-it-pays.md)
COMPILE_AFTER_SAMPLES = 32_768
# function -> samples evaluated on the VM in this process (COMPILE_AFTER_SAMPLES: compiled); weak, so a
# model's functions evicted from their cache are not kept alive here
_vm_samples: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def compiler_available() -> bool:
    """True when a C compiler for CasADi's JIT is on the PATH."""
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


def c_compiler() -> str | None:
    """The C compiler to build shared libraries with: ``$CC`` when set (None if it is not found: the
    user chose it), else ``gcc`` or ``cc`` on the PATH, else None."""
    chosen = os.environ.get("CC", "").strip()
    if chosen:
        return shutil.which(chosen.split()[0])
    return shutil.which("gcc") or shutil.which("cc")


@lru_cache(maxsize=64)
def jit_compiled(f: ca.Function, samples: int = 1) -> ca.Function | None:
    """``f`` mapped over ``samples`` and JIT-compiled (the loop in C); None if no compiler works."""
    if not compiler_available():
        return None
    g = f.map(samples) if samples > 1 else f
    # a map is an MX construct; a single sample is inlined as SX, which compiles to flat code
    kind = ca.MX if samples > 1 else ca.SX
    sym = [kind.sym(g.name_in(i), g.sparsity_in(i)) for i in range(g.n_in())]
    try:
        # call, not g(*sym): a function of one output returns it bare, not in a list
        return ca.Function(f"{f.name()}_jit{samples}", sym, g.call(sym), g.name_in(), g.name_out(), JIT_OPTIONS)
    except RuntimeError as exc:  # no working compiler: the VM gives the same numbers, slower
        warnings.warn(f"JIT compilation of {f.name()} failed, using CasADi's VM ({exc})", RuntimeWarning,
                      stacklevel=2)
        return None


def kernel_when_it_pays(f: ca.Function, samples: int) -> ca.Function | None:
    """The compiled kernel to evaluate ``f`` at ``samples`` more samples with, once the VM's time on ``f`` in
    this process would reach the compile's (:data:`COMPILE_AFTER_SAMPLES`); None before (the VM evaluates
    them, to the same bits) or without a compiler."""
    done = _vm_samples.get(f, 0)
    if done + samples < COMPILE_AFTER_SAMPLES:
        _vm_samples[f] = done + samples
        return None
    _vm_samples[f] = COMPILE_AFTER_SAMPLES
    return jit_compiled(f, CHUNK)


@lru_cache(maxsize=128)
def _mapped(f: ca.Function, n: int, threads: int) -> ca.Function:
    return f.map(n, "thread", threads) if threads > 1 else f.map(n)


def batch_call(f: ca.Function, *args, compiled: bool | None = None, threads: int = 1) -> list[np.ndarray]:
    """Evaluate ``f`` on N samples: each argument is (N, k) (one row per sample) or (k,) (shared).

    All inputs and outputs of ``f`` must be column vectors. Returns one (N, k_out) array per output.
    ``compiled``: True evaluates with the compiled kernel (the VM without a compiler), False on the VM,
    None (default) compiled once it pays (:func:`kernel_when_it_pays`); the numbers are the same.
    ``threads`` > 1 spreads the chunks over that many threads.
    """
    arrays = [np.atleast_2d(np.asarray(a, dtype=float)) for a in args]
    if len(arrays) != f.n_in():
        raise ValueError(f"{f.name()} takes {f.n_in()} inputs, got {len(arrays)}")
    for i, a in enumerate(arrays):
        if a.ndim != 2 or a.shape[1] != f.size1_in(i):
            raise ValueError(f"{f.name()} input {f.name_in(i)} needs {f.size1_in(i)} columns, got shape {a.shape}")
    n = max(len(a) for a in arrays)
    kernel = kernel_when_it_pays(f, n) if compiled is None else jit_compiled(f, CHUNK) if compiled else None
    if kernel is None:
        kernel, rows, calls = f, n, n
    else:
        calls = -(-n // CHUNK)
        rows = calls * CHUNK  # pad to whole chunks; the padding rows repeat the last sample
    inputs = []
    for a in arrays:
        full = np.broadcast_to(a, (n, a.shape[1]))
        if rows > n:
            full = np.concatenate([full, np.broadcast_to(full[-1], (rows - n, a.shape[1]))])
        inputs.append(np.ascontiguousarray(full))
    mapped = _mapped(kernel, calls, threads)
    outputs = [np.zeros((rows, f.size1_out(i))) for i in range(f.n_out())]
    buf, evaluate = mapped.buffer()
    for i, a in enumerate(inputs):
        buf.set_arg(i, memoryview(a))
    for i, o in enumerate(outputs):
        buf.set_res(i, memoryview(o))
    evaluate()
    return [o[:n] for o in outputs]
