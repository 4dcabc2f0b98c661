"""Evaluate a CasADi function over many samples fast: one mapped call, compiled code, zero-copy I/O.

A Python-level CasADi call, converting numpy arrays to ``DM`` and the virtual machine's dispatch in
``map`` each cost more than the dynamics themselves (docs/decisions/0017-batch-evaluation.md). So we
(1) compile, with the system C compiler, a kernel that loops over a fixed chunk of samples in C
(compiled once per function, whatever the batch size), (2) map that kernel over the chunks in one
call, and (3) hand numpy buffers straight to CasADi: a C-ordered (N, k) array is exactly the
column-major (k, N) matrix a mapped function reads, so nothing is copied. Without a compiler, the same
numbers come from CasADi's virtual machine, slower.
"""

from __future__ import annotations

import itertools
import multiprocessing.util
import os
import shutil
import subprocess
import tempfile
import warnings
import weakref
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

try:
    import fcntl
except ImportError:  # not POSIX: no lock, no clean-up of a killed process's folder
    fcntl = None

# -march=native is safe: the kernel is compiled on the machine that runs it. -ffp-contract=off: no fused
# multiply-adds, so the kernel gives the VM's numbers to the bit and which of the two evaluates a batch
# changes nothing (tests/test_dynamics_physics.py)
KERNEL_FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared")
KERNEL_TIMEOUT_S = 300.0  # s: a compiler still running then is stopped (a kernel compiles in 0.2-0.4 s)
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
    """True when a C compiler to build the kernels with is found (:func:`c_compiler`)."""
    return c_compiler() is not None


def c_compiler() -> str | None:
    """The C compiler to build shared libraries with: ``$CC`` when set (None if it is not found: the
    user chose it), else ``gcc`` or ``cc`` on the PATH, else None."""
    chosen = os.environ.get("CC", "").strip()
    if chosen:
        return shutil.which(chosen.split()[0])
    return shutil.which("gcc") or shutil.which("cc")


KERNEL_PREFIX = "omniwmr-opt-kernels-"  # a kernel folder's name in the temporary folder: this, then a random part
STAGING_PREFIX = "omniwmr-opt-kernels.new-"  # a folder being made: not yet held, not yet a kernel folder
OWNER_FILE = ".owner"  # in a kernel folder: locked (flock) by the process that made it, for as long as it runs
_kernel_folders: dict[int, Path] = {}  # pid -> its kernel folder
_kernel_names = itertools.count()


def kernel_folder() -> Path:
    """This process's folder for the kernels it compiles: made at its first compile, removed with what is in it
    when the process exits, a pool's forked worker included. Such a worker leaves by ``os._exit``, which runs
    no destructor, so CasADi's own JIT left its source and library in the temporary folder on every exit. A
    killed process's folder is removed by the next process that makes one (:func:`remove_orphaned_kernels`);
    a folder removed under this process is made again."""
    pid = os.getpid()
    folder = _kernel_folders.get(pid)  # a forked child finds its parent's under the parent's pid, not its own
    if folder is not None and folder.is_dir():
        return folder
    remove_orphaned_kernels()
    # made and locked under another name, then renamed: no other process sees it unheld
    staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX))
    _hold(staging)
    folder = staging.with_name(KERNEL_PREFIX + staging.name[len(STAGING_PREFIX):])
    staging.rename(folder)
    _kernel_folders[pid] = folder
    # run by multiprocessing's exit function: at interpreter exit, and in a worker before its os._exit
    multiprocessing.util.Finalize(None, _remove_kernel_folder, args=(folder, pid), exitpriority=0)
    return folder


def _hold(folder: Path) -> int | None:
    """The folder's owner file, locked for the rest of this process's life (its descriptor, returned, is never
    closed; the system releases the lock when the process ends, however it ends); None where there is no
    ``flock``."""
    if fcntl is None:
        return None
    owner = os.open(folder / OWNER_FILE, os.O_CREAT | os.O_WRONLY, 0o600)
    fcntl.flock(owner, fcntl.LOCK_EX)
    return owner


def _remove_kernel_folder(folder: Path, pid: int) -> None:
    if os.getpid() == pid:  # the process that made it, never a child it forked
        shutil.rmtree(folder, ignore_errors=True)


def remove_orphaned_kernels() -> None:
    """Remove the kernel folders in the temporary folder that no running process holds: their owner was
    killed, so its exit function never ran (a cluster's terminated worker, a timeout). The lock, not a pid,
    says so, which holds across PID namespaces that share the folder. A folder whose owner file cannot be
    opened (another user's) is left; so is every folder where there is no ``flock`` (not POSIX)."""
    if fcntl is None:
        return
    try:
        folders = list(Path(tempfile.gettempdir()).glob(f"{KERNEL_PREFIX}*"))
    except OSError:
        return
    for folder in folders:
        try:
            owner = os.open(folder / OWNER_FILE, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(owner, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            continue  # held: its process is running
        else:
            shutil.rmtree(folder, ignore_errors=True)
        finally:
            os.close(owner)


def compile_library(cc: str, flags, source: Path, library: Path, timeout_s: float) -> subprocess.CompletedProcess:
    """Run the C compiler ``cc`` with ``flags`` on ``source`` into the shared library ``library``, linking
    libm, in ``source``'s folder (where an ``.incbin`` finds its files); its error output kept in ``stderr``.
    Raises ``subprocess.TimeoutExpired`` past ``timeout_s``."""
    return subprocess.run([cc, *flags, str(source), "-o", str(library), "-lm"], cwd=source.parent,
                          stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                          timeout=timeout_s)


@lru_cache(maxsize=64)
def jit_compiled(f: ca.Function, samples: int = 1) -> ca.Function | None:
    """``f`` mapped over ``samples`` and compiled (the loop in C, :data:`KERNEL_FLAGS`, in
    :func:`kernel_folder`), loaded as an external function; None if no compiler works."""
    cc = c_compiler()
    if cc is None:
        return None
    g = f.map(samples) if samples > 1 else f
    # a map is an MX construct; a single sample is inlined as SX, which compiles to flat code
    kind = ca.MX if samples > 1 else ca.SX
    sym = [kind.sym(g.name_in(i), g.sparsity_in(i)) for i in range(g.n_in())]
    name = f"{f.name()}_jit{samples}"
    # call, not g(*sym): a function of one output returns it bare, not in a list
    kernel = ca.Function(name, sym, g.call(sym), g.name_in(), g.name_out())
    try:
        folder = kernel_folder()
        # one file per compile: loading a second library from a path already loaded would hand back the first
        stem = f"{name}_{next(_kernel_names)}"
        generator = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
        generator.add(kernel)
        generator.generate(str(folder) + os.sep)
        library = folder / f"{stem}.so"
        done = compile_library(cc, KERNEL_FLAGS, folder / f"{stem}.c", library, KERNEL_TIMEOUT_S)
        if done.returncode != 0:
            raise RuntimeError(done.stderr.strip()[-500:])
        return ca.external(name, str(library))
    except (RuntimeError, OSError, subprocess.TimeoutExpired) as exc:  # the VM gives the same numbers, slower
        warnings.warn(f"compiling {f.name()} failed, using CasADi's VM ({exc})", RuntimeWarning, stacklevel=2)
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
