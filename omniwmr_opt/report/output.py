"""Write results atomically: folders and files go to a temporary sibling first, then one rename, so a
failed or interrupted run leaves the previous results as they were."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ..plan import json_default


@contextmanager
def atomic_directory(target: str | Path):
    """Yield a temporary directory that replaces ``target`` when the block succeeds."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if target.exists():
        old = target.parent / f".{target.name}.old-{os.getpid()}"
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def temporary_file(path: str | Path, folder: str | Path | None = None) -> Path:
    """A new empty hidden file, named after ``path``, in ``folder`` (default: beside ``path``), to write
    ``path`` into and then rename onto it (:func:`atomic_file`)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent if folder is None else folder)
    os.close(fd)
    return Path(tmp)


def atomic_file(path: str | Path, write) -> Path:
    """Create ``path`` by ``write(temporary_path)`` then one rename: readers never see half a file."""
    path = Path(path)
    tmp = temporary_file(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_json(data: dict, path: Path) -> Path:
    path.write_text(json.dumps(data, indent=2, default=json_default) + "\n")
    return path
