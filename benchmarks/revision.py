"""Run a benchmark's measuring code against another git revision of the package, in the same run.

The revision is checked out in a temporary ``git worktree``; the benchmark script re-runs itself in
worker mode in a subprocess whose ``PYTHONPATH`` puts that worktree's ``omniwmr_opt`` first, and prints
its measurements as JSON lines. The measuring code is this checkout's (so both sides measure the same
thing); it must keep to the API both revisions share.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROW = "BENCHMARK-ROW "


@contextmanager
def worktree(rev: str):
    """A temporary checkout of ``rev``; removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="omniwmr-bench-") as tmp:
        path = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(path), rev], check=True)
        try:
            yield path
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)], check=False)


def package_env(package_root: Path, env: dict | None = None) -> dict:
    """This process's environment with ``env`` added and ``package_root``'s package first on ``PYTHONPATH``:
    for a subprocess that imports that revision's ``omniwmr_opt``."""
    return {**os.environ, **(env or {}), "PYTHONPATH": os.pathsep.join(
        [str(package_root)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))}


def run_worker(script: Path, args: list[str], package_root: Path, env: dict | None = None) -> list[dict]:
    """Run ``script --worker ARGS`` with ``package_root``'s package imported first; its rows."""
    full_env = package_env(package_root, env)
    out = subprocess.run([sys.executable, str(script), "--worker", *args], env=full_env, check=True,
                         stdout=subprocess.PIPE, text=True).stdout
    return [json.loads(line[len(ROW):]) for line in out.splitlines() if line.startswith(ROW)]


def emit(row: dict) -> None:
    """Print one measurement for :func:`run_worker`."""
    print(ROW + json.dumps(row), flush=True)


def revision_name(rev: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev], check=True, stdout=subprocess.PIPE,
                          text=True).stdout.strip()


def current_name() -> str:
    dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                           stdout=subprocess.PIPE, text=True).stdout.strip()
    return revision_name("HEAD") + ("+changes" if dirty else "")
