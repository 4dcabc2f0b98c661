"""The NLP's oracle and derivatives compiled to C, stored beside the cached NLP entry.

CasADi's virtual machine evaluates the functions IPOPT calls every iteration (``nlp``, ``grad_f``,
``jac_g``, ``hess_lag``, :func:`.structured.nlp_derivatives`); the same functions as C code, compiled with
the system compiler at ``-O1``, evaluate the Jacobian and the Hessian about ten times faster and give the
same numbers to the last bit (the generated code performs the VM's operations in the VM's order). One
library per problem structure: ``derivatives.so`` in the cache entry's folder (:mod:`.nlp_cache`; it
counts toward the cache's bound and is evicted with its entry), with the oracle's reverse derivative
``adj1_nlp`` (nlpsol differentiates the oracle once, for the parameters' multipliers).

Compiling takes longer than it saves on one cold solve (docs/decisions/0023-compiled-derivatives-and-solvers.md),
so by default (``OMNIWMR_OPT_COMPILE=background``) an entry without its library is solved on the VM and
queued: :func:`start_queued` (at the end of :func:`omniwmr_opt.solve.solve`, else when this process
exits) hands the queue to one detached process at the lowest priority, which compiles the entries in
turn. Beside the solve, even at the lowest priority, the compile slowed the cold command by 2-3 s on two
cores (docs/decisions/0031-background-compile-priority-first.md). A study's worker process starts its
compile at once (its parent may never build that structure); a multi-start's worker builds with
:data:`LOAD_ONLY` (its parent queued the same structure). The next build of
the structure loads the library. ``wait`` compiles first and solves compiled (the studies' default);
``off`` always uses the VM. A multi-start long enough for it compiles a quick library (``-O0``,
:data:`QUICK_LIB`) before its starts instead (:mod:`.compile_first`); it serves until the optimized one
replaces it.
Without a C compiler (``$CC``, else ``gcc`` or ``cc`` on the PATH: :func:`..dynamics.batch.c_compiler`), or
when the compilation or the loading fails, the VM's functions are used. :func:`backend_of` says which
the functions are: ``"compiled"`` or ``"vm"``.

The background process is ``python -c BOOTSTRAP CC HOLDER FOLDER...``: its priority lowered, it runs this
module's ``__main__``, which compiles the entries in the FOLDERs in turn (HOLDER: the pid of the process
that took their locks for it, or ``free``). Run as ``python -m omniwmr_opt.planners.compiled ...`` it
compiles at the caller's priority.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from ..dynamics.batch import c_compiler, compile_library
from . import nlp_cache

LIB = "derivatives.so"
QUICK_LIB = "derivatives-O0.so"  # compiled unoptimized, in less than half the time: for the command that waits for it
LOCK = ".compiling"  # in the entry folder while a process compiles it (holds its pid)
STALE_LOCK_S = 900.0  # a lock older than this is a killed compile's leftover
FLAGS = ("-O1", "-fPIC", "-shared")  # -O1: as fast as -O3 here, compiled in less time (decision 0023)
QUICK_FLAGS = ("-O0", "-fPIC", "-shared")  # ~3x the VM's speed instead of ~10x (decision 0033)
MODE_ENV = "OMNIWMR_OPT_COMPILE"
MODES = ("background", "wait", "off")
OFF_VALUES = ("off", "0", "no", "false", "vm")  # $OMNIWMR_OPT_COMPILE values meaning "off"
ORACLE_ADJOINT = "adj1_nlp"
COMPILE_TIMEOUT_S = 900.0  # s: a compiler still running then is stopped (the compiles measured take 2-25 s)


LOAD_ONLY = "load"  # a caller's mode (not the environment's): the library if there is one, never a compile


def mode(default: str = "background") -> str:
    """``$OMNIWMR_OPT_COMPILE``: background, wait or off; ``default`` when it is not set (which may also be
    :data:`LOAD_ONLY`)."""
    if default == LOAD_ONLY:  # never a compile; the environment can only turn the library off
        return "off" if os.environ.get(MODE_ENV, "").strip().lower() in OFF_VALUES else LOAD_ONLY
    value = os.environ.get(MODE_ENV, default).strip().lower() or default
    if value in OFF_VALUES:
        return "off"
    if value not in MODES:
        warnings.warn(f"{MODE_ENV}={value!r} is none of {MODES}; compiling in the background", RuntimeWarning,
                      stacklevel=3)
        return "background"
    return value


LIBRARY_KEY = "library"  # in a loaded library's functions: the file they came from (LIB or QUICK_LIB)


def backend_of(functions: dict) -> str:
    """"compiled" when the functions are the compiled library's (either), else "vm"."""
    return "compiled" if all(functions[k].is_a("External") for k in nlp_cache.FUNCTIONS) else "vm"


def library_of(functions: dict) -> str | None:
    """The library file the functions came from (:data:`LIB` or :data:`QUICK_LIB`), None for the VM's."""
    return functions.get(LIBRARY_KEY) if backend_of(functions) == "compiled" else None


def describe(functions: dict) -> str:
    """"vm", "compiled" (the optimized library) or "compiled -O0" (the quick one)."""
    return "compiled -O0" if library_of(functions) == QUICK_LIB else backend_of(functions)


def attach(functions: dict, key: str, default_mode: str = "background") -> dict:
    """``functions`` (the VM's, as :func:`.nlp_cache.functions` returned them for ``key``) replaced by the
    compiled library of that cache entry when it exists; else, as ``mode(default_mode)`` says, compiled
    now, compiled in the background (meanwhile the entry's :data:`QUICK_LIB` if a command compiled one for
    its starts, else the VM's), or the VM's. ``wait`` while another process compiles the entry returns the
    VM's (:meth:`.nlp.CollocationNLP.adopt_library` takes the library later). ``functions`` that are
    already a library's (:func:`load_entry` loaded them) are not loaded again. Never raises for a missing
    or broken compiler."""
    how = mode(default_mode)
    root = nlp_cache.cache_dir()
    cc = c_compiler()
    if how == "off" or root is None or cc is None or library_of(functions) == LIB:
        return functions
    folder = root / key
    lib = folder / LIB
    if lib.is_file():
        loaded = load(lib, functions)
        if loaded is not None:
            return loaded
        with contextlib.suppress(OSError):
            lib.unlink()  # a damaged library: compiled again below
    if not (folder / nlp_cache.FILE).is_file() and not nlp_cache.pending(key):
        return functions  # no library to put where the cache could not store the entry (read-only, evicted)
    if how == "wait":
        nlp_cache.store_deferred(key)  # compiled now, from the stored entry's folder
        if compile_entry(folder, cc, functions if backend_of(functions) == "vm" else None):
            return load(lib, functions) or functions
        return functions
    quick = functions if library_of(functions) == QUICK_LIB else None
    if quick is None and (folder / QUICK_LIB).is_file():
        quick = load(folder / QUICK_LIB, functions)
        if quick is None:
            _drop_quick(folder)  # a damaged quick library: the optimized one follows
    if how == LOAD_ONLY:
        return quick or functions
    if multiprocessing.parent_process() is None:
        queue_compile(folder, cc)
    else:
        nlp_cache.store_deferred(key)  # compiled from the stored entry, now
        start_background([folder], cc)
    return quick or functions


# the functions' own names (planners/structured.py, planners/nlp.py): the library's symbols
NAMES = {"nlp": "nlp", "grad_f": "nlp_grad_f", "jac_g": "nlp_jac_g", "hess_lag": "nlp_hess_l",
         "objective_terms": "objective_terms"}


def load_entry(key: str, n_x: int, n_g: int, n_p: int, default_mode: str = "background") -> dict | None:
    """The functions of cache entry ``key`` straight from its compiled library, without reading the entry's
    (much larger) VM functions; None when there is no library, it does not load, its sizes are not
    (``n_x`` variables, ``n_g`` constraints, ``n_p`` parameters), or ``mode(default_mode)`` is ``off``. The
    entry is marked used. The library was compiled from that entry's functions (:func:`compile_entry`), so
    the sizes guard against a stale one."""
    root, how = nlp_cache.cache_dir(), mode(default_mode)
    if how == "off" or root is None or c_compiler() is None:
        return None
    folder = root / key
    lib = library_file(folder)
    if how == "wait" and lib is not None and lib.name == QUICK_LIB:
        return None  # waiting for the optimized library: the quick one does not do
    if lib is None or not (folder / nlp_cache.FILE).is_file():
        return None
    try:
        out = {k: ca.external(NAMES[k], str(lib)) for k in nlp_cache.FUNCTIONS}
        out["nlp"].reverse(1)  # the oracle's adjoint, which nlpsol needs (ORACLE_ADJOINT)
    except RuntimeError:
        return None
    f = out["nlp"]
    if f.size1_in(0) != n_x or f.size1_in(1) != n_p or f.size1_out(1) != n_g:
        return None
    with contextlib.suppress(OSError):
        os.utime(folder)  # used now (least recently used entries are evicted first)
    return {**out, LIBRARY_KEY: lib.name}


def compile_target(key: str) -> tuple[Path, str] | None:
    """(the entry's folder, the C compiler) when this process may compile cache entry ``key`` now: the mode
    is ``background``, there is a compiler, the entry is stored (or this process stores it when asked:
    :func:`.nlp_cache.store_deferred`), it has no library and no live process compiles it; else None."""
    root, cc = nlp_cache.cache_dir(), c_compiler()
    if mode() != "background" or root is None or cc is None:
        return None
    folder = root / key
    stored = (folder / nlp_cache.FILE).is_file() or nlp_cache.pending(key)
    if not stored or library_file(folder) is not None:
        return None
    if (folder / LOCK).exists() and not _stale(folder / LOCK):
        return None
    return folder, cc


def library_file(folder: Path) -> Path | None:
    """The entry's compiled library: :data:`LIB`, else :data:`QUICK_LIB`, else None."""
    return next((folder / name for name in (LIB, QUICK_LIB) if (folder / name).is_file()), None)


def load(lib: Path, functions: dict) -> dict | None:
    """The four functions from the compiled ``lib``, or None when it cannot be loaded or does not match
    ``functions`` (the sizes and sparsities IPOPT relies on)."""
    try:
        out = {k: ca.external(functions[k].name(), str(lib)) for k in nlp_cache.FUNCTIONS}
        out["nlp"].reverse(1)  # the oracle's adjoint, which nlpsol needs (ORACLE_ADJOINT)
    except RuntimeError:
        return None
    for k, f in out.items():
        ref = functions[k]
        if f.n_in() != ref.n_in() or f.n_out() != ref.n_out() or any(
                f.sparsity_in(i) != ref.sparsity_in(i) for i in range(ref.n_in())) or any(
                f.sparsity_out(i) != ref.sparsity_out(i) for i in range(ref.n_out())):
            return None
    return {**out, LIBRARY_KEY: lib.name}


# the GNU assembler's ELF directives (.incbin, .hidden, .type) are what binary_arrays writes; gcc and clang
# on Linux take them
ELF = sys.platform.startswith("linux")


def generated_source(functions: dict, folder: Path) -> str:
    """CasADi's C source of the four functions and the oracle's adjoint, as it writes it (generated in
    ``folder``); :func:`binary_arrays` or :func:`literal_arrays` then rewrites its large constant arrays."""
    cg = ca.CodeGenerator("generated.c", {"with_header": False, "verbose": False})  # no comment per operation
    for k in nlp_cache.FUNCTIONS:
        cg.add(functions[k])
    cg.add(functions["nlp"].reverse(1))  # named adj1_nlp: external("nlp") finds it and can be differentiated
    cg.generate(str(folder) + os.sep)
    path = folder / "generated.c"
    source = path.read_text()
    path.unlink()
    return source


# a constant array of CasADi's generated C: the sparsity patterns and index lists (casadi_s*), the
# constant matrices (casadi_c*), one number per element
_ARRAY = re.compile(r"static const (casadi_int|casadi_real) (casadi_[sc]\d+)\[(\d+)\] = \s*\{([^{}]*)\};")
_TYPES = {"long long int": "i8", "long int": f"i{ctypes.sizeof(ctypes.c_long)}", "int": "i4", "double": "f8",
          "float": "f4"}  # the C types CasADi may write for casadi_int and casadi_real, as NumPy's
_OCTAL = np.array([f"\\{i:03o}".encode() for i in range(256)])  # byte -> its escape, of fixed width
LITERAL_MIN = 256  # elements: below this, an array stays as CasADi wrote it


def rewrite_arrays(source: str, write) -> str:
    """CasADi's generated C with each constant array of at least :data:`LITERAL_MIN` elements replaced by
    ``write(kind, name, values)`` (``kind`` its C type name, ``values`` its elements as this machine's NumPy
    array); the array's name then refers to the new definition. An array it cannot read (an element that
    is not a plain number, a type it does not know) stays as it was."""
    dtypes = {}
    for name in ("casadi_int", "casadi_real"):
        found = re.search(rf"#define {name} (.+)", source)
        if found and found.group(1).strip() in _TYPES:
            dtypes[name] = np.dtype(_TYPES[found.group(1).strip()])

    def replaced(match: re.Match) -> str:
        kind, name, count, body = match.group(1), match.group(2), int(match.group(3)), match.group(4)
        if count < LITERAL_MIN or kind not in dtypes:
            return match.group(0)
        try:
            with warnings.catch_warnings():  # older NumPy warns where it stops reading early (counted below)
                warnings.simplefilter("ignore", DeprecationWarning)
                values = np.fromstring(body, dtype=dtypes[kind], sep=",")
        except ValueError:  # NumPy 2 raises instead: an element such as casadi_inf
            return match.group(0)
        if values.size != count or body.count(",") != count - 1:
            return match.group(0)
        return f"{write(kind, name, values)}\n#undef {name}\n#define {name} ({name}_data)"

    return _ARRAY.sub(replaced, source)


def literal_arrays(source: str) -> str:
    """CasADi's generated C with its large constant arrays (:func:`rewrite_arrays`) written as one string
    literal of their bytes each, in a union with the array (the same values, the array's alignment): a
    compiler reads one literal far faster than one number per element, which were most of the compile at
    a long grid's hundreds of thousands of indices (docs/decisions/0033-one-blas-thread-compile-in-the-command.md). The bytes are
    this machine's, for the library compiled here."""

    def literal(kind: str, name: str, values: np.ndarray) -> str:
        data = _OCTAL[np.frombuffer(values.tobytes(), np.uint8)].tobytes().decode("ascii")
        return (f"static const union {{ char bytes[{values.nbytes}]; {kind} values[{values.size}]; }} {name}_u = "
                f"{{\"{data}\"}};\n#define {name}_data ({name}_u.values)")

    return rewrite_arrays(source, literal)


def binary_arrays(source: str, folder: Path) -> str:
    """CasADi's generated C with its large constant arrays (:func:`rewrite_arrays`) written to ``folder`` as
    this machine's bytes (``<name>.bin``), which the assembler copies into the library (``.incbin``, found
    in the compiler's working directory: compile in ``folder``): nothing for the compiler to parse, half
    the quick compile of a long grid's library (docs/decisions/0036-constant-arrays-as-binary.md). The
    symbols are hidden: not exported from the library."""

    def included(kind: str, name: str, values: np.ndarray) -> str:
        (folder / f"{name}.bin").write_bytes(values.tobytes())
        symbol = f"{name}_data"
        return (f"extern const {kind} {symbol}[{values.size}] __attribute__((visibility(\"hidden\")));\n"
                f"__asm__(\".section .rodata\\n.balign 16\\n.globl {symbol}\\n.hidden {symbol}\\n"
                f".type {symbol}, @object\\n.size {symbol}, {values.nbytes}\\n{symbol}:\\n"
                f".incbin \\\"{name}.bin\\\"\\n.previous\");")

    return rewrite_arrays(source, included)


def _drop_quick(folder: Path) -> None:
    """Remove the entry's quick library (replaced by the optimized one, or damaged), if it is there."""
    with contextlib.suppress(OSError):
        (folder / QUICK_LIB).unlink(missing_ok=True)


def take_lock(folder: Path) -> bool:
    """Create the entry's lock, holding this process's pid; False when another process holds it (a lock
    older than ``STALE_LOCK_S`` is a killed compile's and is taken over) or the entry is not writable."""
    lock = folder / LOCK
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        if not _stale(lock):
            return False
        try:
            lock.unlink()
        except FileNotFoundError:
            pass
        except OSError:
            return False  # a stale lock that cannot be removed: the entry is not ours to compile
        return take_lock(folder)
    except OSError:
        return False  # not writable, or evicted meanwhile
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    return True


def compile_entry(folder: Path, cc: str, functions: dict | None = None, locked: bool = False,
                  quick: bool = False) -> bool:
    """Generate and compile the entry in ``folder`` into its ``LIB`` (atomically; the lock file held
    meanwhile, then removed), or with ``quick`` into its :data:`QUICK_LIB` (``QUICK_FLAGS``; the ``LIB``
    serves instead when it is there). ``functions``: the entry's, if already loaded; ``locked``: the
    caller took the lock (:func:`start_queued`), and this process now holds it. True when the library is in
    place. A ``LIB`` put in place replaces the quick one."""
    lock = folder / LOCK
    name, flags = (QUICK_LIB, QUICK_FLAGS) if quick else (LIB, FLAGS)
    if locked:
        try:
            if lock.read_text() != str(os.getpid()):
                return False  # taken over meanwhile (it went stale): another process compiles it
            lock.write_text(str(os.getpid()))  # touched: not stale while this process compiles it
        except OSError:
            return False
    elif not take_lock(folder):
        return False  # another process is compiling it
    if (folder / LIB).is_file() or (folder / name).is_file():
        with contextlib.suppress(OSError):
            lock.unlink()
        if not quick and (folder / LIB).is_file():
            _drop_quick(folder)  # the optimized library serves now
        return True  # compiled meanwhile by another process
    try:
        if functions is None:
            functions = dict(zip(nlp_cache.FUNCTIONS, ca.FileDeserializer(str(folder / nlp_cache.FILE)).unpack()))
        with tempfile.TemporaryDirectory(prefix=".compile-", dir=folder) as tmp:
            target, source = Path(tmp) / name, Path(tmp) / "derivatives.c"
            generated = generated_source(functions, Path(tmp))
            # the arrays as binary files where the assembler is ELF's; a compiler whose assembler refuses
            # them (not GNU's or LLVM's) is given the string literals
            for binary in (True, False) if ELF else (False,):
                source.write_text(binary_arrays(generated, Path(tmp)) if binary else literal_arrays(generated))
                done = compile_library(cc, flags, source, target, COMPILE_TIMEOUT_S)
                if done.returncode == 0:
                    break
            if done.returncode != 0 or not target.is_file():
                warnings.warn(f"compiling the NLP derivatives with {cc} failed; using CasADi's VM "
                              f"({done.stderr.strip()[-500:]})", RuntimeWarning, stacklevel=2)
                return False
            os.replace(target, folder / name)
            if not quick:
                _drop_quick(folder)
    except (OSError, RuntimeError, ValueError, subprocess.TimeoutExpired) as exc:  # an evicted entry, a full
        # disk, a damaged entry file or source, a compiler that hangs
        warnings.warn(f"compiling the NLP derivatives failed; using CasADi's VM ({exc})", RuntimeWarning, stacklevel=2)
        return False
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
    with contextlib.suppress(OSError):
        nlp_cache.evict(folder.parent, keep=folder.name)  # the library counts toward the cache's bound
    return True


# the background process's first lines, before any import: the lowest priority, its imports (1-2 s)
# included, so that whatever runs beside it keeps the cores. Its own session is its own scheduling group
# where Linux groups by session (autogroup), and a group's nice is what weighs it against the other
# groups (the process's nice alone would leave it half the machine); decision 0031
BOOTSTRAP = """import os, runpy
try:
    os.nice(19)
except (AttributeError, OSError):
    pass
try:
    with open("/proc/self/autogroup", "w") as f:
        f.write("19")
except OSError:
    pass
runpy.run_module("omniwmr_opt.planners.compiled", run_name="__main__", alter_sys=True)
"""


def start_background(folders: list[Path], cc: str, locked: bool = False) -> None:
    """Compile the entries in ``folders`` in turn in one detached process (it outlives this one) at the
    lowest priority (:data:`BOOTSTRAP`). ``locked``: this process took their locks (:func:`start_queued`),
    which the child then holds (and removes, for entries it does not reach); else an entry whose lock a
    live process holds is left out."""
    if not locked:
        folders = [f for f in folders if not (f / LOCK).exists() or _stale(f / LOCK)]
    if not folders:
        return
    package_parent = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([package_parent] + (
        [os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}
    try:
        subprocess.Popen([sys.executable, "-c", BOOTSTRAP, cc, str(os.getpid()) if locked else "free",
                          *map(str, folders)],
                         env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True, cwd=folders[0].parent)
    except OSError:
        if locked:  # no process will compile them: the next build queues them again
            for folder in folders:
                with contextlib.suppress(OSError):
                    (folder / LOCK).unlink()


_queue: dict[Path, str] = {}  # entry folder -> C compiler: the background compiles not handed over yet


def queue_compile(folder: Path, cc: str) -> None:
    """Queue the entry in ``folder`` for :func:`start_queued` (at the latest when this process exits)."""
    if not _queue:
        atexit.register(start_queued)  # unregistered again when the queue is handed over
    _queue[folder] = cc


def queued() -> list[Path]:
    """The entry folders queued for a background compile, not handed over yet."""
    return list(_queue)


def start_queued() -> None:
    """Compile the queued entries now, in the background (:func:`start_background`, one process per
    compiler). Each entry's lock is taken here first, so that a build meanwhile (another process's, the
    next command's) sees it being compiled; an entry with its library, one not stored (a deferred store
    that failed: :func:`.nlp_cache.stores_deferred`), or one whose lock another process holds, is left
    out. Call it from a long-lived process (a notebook) to compile before it exits."""
    atexit.unregister(start_queued)
    queue = dict(_queue)
    _queue.clear()
    by_cc: dict[str, list[Path]] = {}
    for folder, cc in queue.items():
        if (folder / nlp_cache.FILE).is_file() and not (folder / LIB).is_file() and take_lock(folder):
            by_cc.setdefault(cc, []).append(folder)
    for cc, folders in by_cc.items():
        start_background(folders, cc, locked=True)


def _stale(lock: Path) -> bool:
    try:
        return time.time() - lock.stat().st_mtime > STALE_LOCK_S
    except OSError:
        return True


def _compile_in_turn(cc: str, holder: str, folders: list[Path]) -> None:
    """The background process: each entry compiled in turn. ``holder``: the pid of the process that took
    their locks for this one (or "free": none taken); the locks of the entries it does not reach (an
    error, a SIGTERM) are removed on the way out."""
    locked = holder != "free"
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # the finally below runs on a polite kill too
    remaining = list(folders)
    if locked:  # the locks handed over are this process's now, and touched (the queue may take a while)
        for folder in folders:
            with contextlib.suppress(OSError):
                if (folder / LOCK).read_text() == holder:
                    (folder / LOCK).write_text(str(os.getpid()))
    try:
        while remaining:
            compile_entry(remaining[0], cc, locked=locked)
            remaining.pop(0)
    finally:
        if locked:
            for folder in remaining:
                with contextlib.suppress(OSError):
                    if (folder / LOCK).read_text() in (str(os.getpid()), holder):
                        (folder / LOCK).unlink()


if __name__ == "__main__":  # the background compile: BOOTSTRAP CC HOLDER FOLDER... (priority lowered)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _compile_in_turn(sys.argv[1], sys.argv[2], [Path(f) for f in sys.argv[3:]])
