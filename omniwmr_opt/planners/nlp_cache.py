"""On-disk cache of the collocation NLP's symbolic functions (CasADi's own serialization).

An entry holds the oracle and its exact derivatives (CasADi's ``FileSerializer``), in a folder named by a hash of
everything the functions are built from: the model, the time grid and transcription, the seam targets
and torch directions, the scalings (tolerances, torque limits) and the objective's constants, together
with a fingerprint of the code that builds them and the CasADi version. Bounds (limits, a fixed mount)
and NLP parameters (weights, keep-out edge, sign smoothing) are not in the key: problems that differ
only in those share an entry.

Location: ``$OMNIWMR_OPT_CACHE`` if set (``off`` disables the cache), else
``$XDG_CACHE_HOME/omniwmr-opt/nlp`` (``~/.cache/omniwmr-opt/nlp``). Clear it with
``omniwmr-opt cache clear`` or by deleting the folder; it is rebuilt on demand.

Bound: ``$OMNIWMR_OPT_CACHE_SIZE`` (``500M``, ``2G``, plain bytes; ``0`` for none), default 1 GB. Every
load marks its entry used (the folder's modification time); after every store the least recently used
entries are deleted until the entries fit, never the one just stored. Several processes may share the
folder: an entry another process deletes first is skipped, and a half-written entry (a hidden folder) is
left alone unless it is older than ``STALE_TMP_S``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import tempfile
import time
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import ConfigError

FUNCTIONS = ("nlp", "grad_f", "jac_g", "hess_lag", "objective_terms")
FILE = "functions.casadi"
# the modules whose code shapes the symbolic functions: a change to any of them invalidates the cache
SOURCES = ("planners/nlp.py", "planners/phases.py", "planners/structured.py", "planners/transcription.py", "planners/baseline.py",
           "dynamics/chain.py", "dynamics/coupled.py", "dynamics/rigid_body.py", "dynamics/mecanum.py",
           "dynamics/kinematics.py", "model/robot.py", "model/urdf_arm.py", "paths/seam.py", "paths/timelaw.py")
SIZE_ENV = "OMNIWMR_OPT_CACHE_SIZE"
DEFAULT_BOUND = 1_000_000_000  # 1 GB: ~100 structures of 5-15 MB (an afternoon of solves and studies left 34, 385 MB)
STALE_TMP_S = 3600.0  # a hidden (half-written or being-deleted) folder older than this is a crashed process's leftover
_UNITS = {"": 1, "k": 10**3, "m": 10**6, "g": 10**9, "t": 10**12}


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is switched off."""
    env = os.environ.get("OMNIWMR_OPT_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("off", "0", "no", "") else Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "omniwmr-opt" / "nlp"


@lru_cache(maxsize=1)
def code_fingerprint() -> str:
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(ca.__version__.encode())
    for rel in SOURCES:
        digest.update((root / rel).read_bytes())
    return digest.hexdigest()


def structure_key(*parts) -> str:
    """Hash of ``parts`` (numbers, strings, numpy arrays, nested tuples) and the code fingerprint."""
    digest = hashlib.sha256(code_fingerprint().encode())

    def feed(obj):
        if isinstance(obj, np.ndarray):
            digest.update(repr((obj.dtype.str, obj.shape)).encode())
            digest.update(np.ascontiguousarray(obj).tobytes())
        elif isinstance(obj, (tuple, list)):
            digest.update(b"(")
            for item in obj:
                feed(item)
            digest.update(b")")
        else:
            digest.update(repr(obj).encode())
        digest.update(b";")

    feed(parts)
    return digest.hexdigest()[:32]


def parse_size(text: str) -> int:
    """Bytes from ``500M``, ``2G``, ``1.5g``, ``800k``, ``2GB``, ``2GiB`` (k, M, G, T: powers of 1000; with
    ``i``: of 1024) or plain bytes (``123456``)."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d*)?|\.\d+)\s*([kmgt]?)(i?)b?\s*", str(text), re.IGNORECASE)
    if m is None or (m.group(3) and not m.group(2)):
        raise ValueError(f"not a size: {text!r}")
    unit = m.group(2).lower()
    factor = 1024 ** " kmgt".index(unit) if m.group(3) else _UNITS[unit]
    return int(float(m.group(1)) * factor)


def cache_bound() -> int | None:
    """The most bytes the entries may take (``$OMNIWMR_OPT_CACHE_SIZE``, default 1 GB), None for no bound."""
    env = os.environ.get(SIZE_ENV)
    if env is None or not env.strip():
        return DEFAULT_BOUND
    try:
        bound = parse_size(env)
    except ValueError:
        raise ConfigError(f"{SIZE_ENV}={env!r} is not a size: give bytes or a number with a unit, "
                          f"e.g. 500M or 2G (0 for no bound)") from None
    return bound or None


def format_size(nbytes: int) -> str:
    """``123.4 MB``, ``1.0 GB`` (powers of 1000, as the bound is written)."""
    return f"{nbytes / 1e9:.1f} GB" if nbytes >= 1e9 else f"{nbytes / 1e6:.1f} MB"


def _tree_size(path: Path) -> int:
    """Bytes of the files under ``path``; raises OSError if it vanishes meanwhile."""
    total = 0
    for item in os.scandir(path):
        total += _tree_size(Path(item.path)) if item.is_dir(follow_symlinks=False) else item.stat().st_size
    return total


def _newest_mtime(path: Path) -> float:
    newest = path.stat().st_mtime
    for item in os.scandir(path):
        newest = max(newest, item.stat(follow_symlinks=False).st_mtime)
    return newest


def entries(root: Path) -> list[tuple[float, str, int]]:
    """(last used, name, bytes) of every complete entry under ``root``, least recently used first; entries
    that vanish while they are looked at (another process evicting them) are skipped."""
    found = []
    try:
        items = list(os.scandir(root))
    except OSError:
        return []
    for item in items:
        try:
            if item.name.startswith(".") or not item.is_dir(follow_symlinks=False):
                continue
            found.append((item.stat().st_mtime, item.name, _tree_size(Path(item.path))))
        except OSError:
            continue
    return sorted(found)


def _remove(folder: Path) -> None:
    """Delete an entry: renamed to a hidden folder first (atomic), so no process sees it half deleted."""
    doomed = folder.with_name(f".evict-{folder.name}-{os.getpid()}")
    try:
        folder.rename(doomed)
    except OSError:  # gone already (another process evicted it) or in use where rename is refused
        return
    shutil.rmtree(doomed, ignore_errors=True)


def evict(root: Path, keep: str | None = None, bound: int | None = None) -> int:
    """Delete least recently used entries until they take at most ``bound`` bytes (None: ``cache_bound()``),
    never ``keep``; also deletes hidden leftovers older than ``STALE_TMP_S``. Returns the bytes freed."""
    bound = cache_bound() if bound is None else bound
    now = time.time()
    try:
        hidden = [Path(d.path) for d in os.scandir(root) if d.name.startswith(".") and d.is_dir(follow_symlinks=False)]
    except OSError:
        return 0
    for folder in hidden:
        try:
            stale = now - _newest_mtime(folder) > STALE_TMP_S
        except OSError:
            continue
        if stale:
            shutil.rmtree(folder, ignore_errors=True)
    if bound is None:
        return 0
    found = entries(root)
    total = sum(size for _, _, size in found)
    freed = 0
    for _, name, size in found:
        if total <= bound:
            break
        if name == keep:
            continue
        _remove(root / name)
        total -= size
        freed += size
    return freed


_deferred: dict[str, dict] | None = None  # key -> functions built here, not stored yet (within stores_deferred)


@contextlib.contextmanager
def stores_deferred():
    """Within it, an entry this process builds is written to the cache at :func:`store_deferred` (at the
    latest on leaving) instead of at once: the command writes it while its animation renders, not before
    its first start (docs/decisions/0034-cached-labels-deferred-store.md). Meanwhile this process takes the
    functions from memory; another process that builds the same structure stores it itself."""
    global _deferred
    outer = _deferred is not None
    if not outer:
        _deferred = {}
    try:
        yield
    finally:
        if not outer:
            try:
                store_deferred()
            finally:
                _deferred = None


def pending(key: str | None) -> bool:
    """Whether entry ``key`` was built here and waits for :func:`store_deferred`."""
    return _deferred is not None and key in _deferred


def store_deferred(key: str | None = None) -> None:
    """Write the entries waiting within :func:`stores_deferred` now (only ``key``'s, if given): one that
    another process stored meanwhile is left as it is."""
    if not _deferred:
        return
    root = cache_dir()
    for name in ([key] if key is not None else list(_deferred)):
        built = _deferred.pop(name, None)
        if built is not None and root is not None and not (root / name / FILE).is_file():
            _store(root, name, built)


def functions(key: str, build) -> tuple[dict, str]:
    """The functions stored under ``key`` ("hit", the entry marked used), else ``build()``'s, stored and the
    cache trimmed to its bound ("miss"; within :func:`stores_deferred`, stored later), or built and not
    stored when the cache is off or not writable ("off")."""
    root = cache_dir()
    if root is None:
        return build(), "off"
    cache_bound()  # a malformed bound fails here, before the build
    if pending(key):
        return _deferred[key], "hit"
    folder = root / key
    if (folder / FILE).is_file():
        try:
            loaded = ca.FileDeserializer(str(folder / FILE)).unpack()
        except RuntimeError:  # a damaged entry (or one evicted while it was read): rebuild it
            shutil.rmtree(folder, ignore_errors=True)
        else:
            # last used: the least recently used entries are evicted first (a read-only cache, or one
            # evicted meanwhile: the functions are loaded all the same)
            with contextlib.suppress(OSError):
                os.utime(folder)
            return dict(zip(FUNCTIONS, loaded)), "hit"
    built = build()
    if _deferred is not None:
        _deferred[key] = built
        return built, "miss"
    return built, _store(root, key, built)


def _store(root: Path, key: str, built: dict) -> str:
    """Write ``built`` as entry ``key`` (atomically) and trim the cache to its bound: "miss", or "off" when
    the cache is not writable."""
    folder = root / key
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=root))
        # one stream for all of them: the per-point functions they share are stored (and loaded) once
        writer = ca.FileSerializer(str(tmp / FILE))
        writer.pack([built[name] for name in FUNCTIONS])
        del writer  # flushes and closes the file
        try:
            tmp.rename(folder)  # atomic: parallel workers building the same entry cannot mix files
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)  # another process stored it first
    except (OSError, RuntimeError):  # not writable, a full disk (CasADi's serializer raises RuntimeError)
        return "off"
    with contextlib.suppress(OSError):  # (evicted meanwhile by another process: nothing to mark)
        os.utime(folder)  # used now (the renamed folder's time is when its file was created)
    evict(root, keep=key)
    return "miss"


def usage() -> tuple[Path | None, int, int]:
    """(folder, number of entries, bytes of the entries)."""
    root = cache_dir()
    if root is None or not root.is_dir():
        return root, 0, 0
    found = entries(root)
    return root, len(found), sum(size for _, _, size in found)


def clear() -> tuple[Path | None, int]:
    """Delete every entry; returns (folder, bytes freed)."""
    root = cache_dir()
    size = 0
    if root is not None and root.is_dir():
        size = _tree_size(root)
        shutil.rmtree(root)
    return root, size
