"""Machine-written benchmark records: one JSON file per run in ``benchmarks/results/``.

A record holds the command, the UTC date, the git revision (``+changes`` when tracked files differ from
it), the machine and every row the benchmark printed, in sections (this checkout, another revision, ...).
The documentation's benchmarks page is rendered from these files (``docs/hooks.py``); no one types them.
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
from datetime import UTC, datetime
from pathlib import Path

from revision import ROOT, current_name

RESULTS = ROOT / "benchmarks" / "results"


def machine() -> dict:
    """What the numbers were measured on."""
    try:
        import casadi

        casadi_version = casadi.__version__
    except ImportError:  # pragma: no cover - casadi is a dependency
        casadi_version = None
    return {"node": platform.node(), "cpus": os.cpu_count(), "system": platform.system(),
            "machine": platform.machine(), "processor": platform.processor() or None,
            "python": platform.python_version(), "casadi": casadi_version}


def _plain(value):
    """``value`` with numpy scalars and arrays turned into JSON numbers and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def write_record(benchmark: str, sections: list[dict], summary: list[str] = (), argv: list[str] | None = None,
                 folder: Path = RESULTS) -> Path:
    """Write one run's record; ``sections`` are ``{"title": ..., "rows": [dict, ...]}`` and ``summary``
    the derived lines the benchmark printed (ratios, targets). Returns the file's path."""
    now = datetime.now(UTC)
    argv = sys.argv if argv is None else argv
    command = "python " + " ".join(shlex.quote(a) for a in [os.path.relpath(argv[0], ROOT), *argv[1:]])
    record = {"benchmark": benchmark, "command": command, "date": now.strftime("%Y-%m-%dT%H:%M:%SZ"),
              "revision": current_name(), "machine": machine(), "sections": _plain(sections),
              "summary": list(summary)}
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{benchmark}-{now.strftime('%Y%m%dT%H%M%SZ')}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n")
    tmp.replace(path)
    print(f"\nrecord: {os.path.relpath(path, ROOT)}")
    return path
