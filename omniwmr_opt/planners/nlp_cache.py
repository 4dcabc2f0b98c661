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
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

FUNCTIONS = ("nlp", "grad_f", "jac_g", "hess_lag")
FILE = "functions.casadi"
# the modules whose code shapes the symbolic functions: a change to any of them invalidates the cache
SOURCES = ("planners/nlp.py", "planners/structured.py", "planners/transcription.py", "planners/baseline.py",
           "dynamics/coupled.py", "dynamics/rigid_body.py", "dynamics/mecanum.py", "dynamics/kinematics.py",
           "model/robot.py", "paths/seam.py", "paths/timelaw.py")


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


def functions(key: str, build) -> tuple[dict, str]:
    """The functions stored under ``key`` ("hit"), else ``build()``'s, stored ("miss"), or built and not
    stored when the cache is off or not writable ("off")."""
    root = cache_dir()
    if root is None:
        return build(), "off"
    folder = root / key
    if (folder / FILE).is_file():
        try:
            loaded = ca.FileDeserializer(str(folder / FILE)).unpack()
            return dict(zip(FUNCTIONS, loaded)), "hit"
        except RuntimeError:  # a damaged entry: rebuild it
            shutil.rmtree(folder, ignore_errors=True)
    built = build()
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=root))
        # one stream for all four: the per-point functions they share are stored (and loaded) once
        writer = ca.FileSerializer(str(tmp / FILE))
        writer.pack([built[name] for name in FUNCTIONS])
        del writer  # flushes and closes the file
        try:
            tmp.rename(folder)  # atomic: parallel workers building the same entry cannot mix files
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)  # another process stored it first
    except OSError:
        return built, "off"
    return built, "miss"


def usage() -> tuple[Path | None, int, int]:
    """(folder, number of entries, bytes)."""
    root = cache_dir()
    if root is None or not root.is_dir():
        return root, 0, 0
    entries = [d for d in root.iterdir() if d.is_dir() and not d.name.startswith(".")]
    size = sum(f.stat().st_size for f in root.rglob("*") if f.is_file())
    return root, len(entries), size


def clear() -> tuple[Path | None, int]:
    """Delete every entry; returns (folder, bytes freed)."""
    root, _, size = usage()
    if root is not None and root.is_dir():
        shutil.rmtree(root)
    return root, size
