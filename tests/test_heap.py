"""The IPOPT process's heap keeps what MUMPS frees (planners/heap.py): a repeated solve no longer faults its
workspace in again, and its iterates are the same to the bit as with the system's allocator settings."""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.planners.heap import HEAP_ENV

ROOT = Path(__file__).resolve().parents[1]

# one process: case 2's NLP at 60 intervals solved twice from the baseline; the page faults of the second solve
# (the first one also faults in what the process touches for the first time) and its primal solution
CHILD = """
import json, resource, sys
import numpy as np
from omniwmr_opt.planners import baseline_plan
from omniwmr_opt.planners.heap import keep_freed_memory
from omniwmr_opt.planners.nlp import build_nlp
from omniwmr_opt.planners.solving import initial_guess, solve_nlp
from omniwmr_opt.problem import load_problem

problem = load_problem("problems/case2_zigzag_offset.yaml")
nlp = build_nlp(problem, 60, cache=False)
x0 = initial_guess(nlp, baseline_plan(problem), None)
solve_nlp(nlp, x0, None, progress=False)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
sol = solve_nlp(nlp, x0, None, progress=False)
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
np.save(sys.argv[1], sol.x)
print(json.dumps({"faults": faults, "kept": keep_freed_memory(), "iterations": sol.iterations}))
"""


def _solve_twice(tmp_path: Path, heap: str) -> tuple[dict, np.ndarray]:
    out = tmp_path / f"x_{heap or 'kept'}.npy"
    env = {**os.environ, HEAP_ENV: heap, "OMNIWMR_OPT_COMPILE": "off"}
    done = subprocess.run([sys.executable, "-c", CHILD, str(out)], cwd=ROOT, env=env, capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1]), np.load(out)


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's allocator only")
def test_repeated_solve_reuses_the_freed_workspace_and_gives_the_same_iterates(tmp_path):
    kept, x_kept = _solve_twice(tmp_path, "")
    system, x_system = _solve_twice(tmp_path, "system")
    assert kept["kept"] and not system["kept"]
    # with the system's settings every iteration maps MUMPS's workspace afresh (~40 000 faults per solve here);
    # kept, a repeated solve touches almost no new page (~600). No mapping apart but trimming still on leaves
    # ~3 200: the bound tells the two apart
    assert system["faults"] > 10_000
    assert kept["faults"] < 0.04 * system["faults"]
    assert kept["iterations"] == system["iterations"]
    np.testing.assert_array_equal(x_kept, x_system)


def test_the_allocator_left_as_it_is_on_request(monkeypatch):
    from omniwmr_opt.planners.heap import SYSTEM_VALUES, keep_freed_memory

    for value in SYSTEM_VALUES + ("System ",):
        monkeypatch.setenv(HEAP_ENV, value)
        assert keep_freed_memory.__wrapped__() is False, value
    monkeypatch.setenv(HEAP_ENV, "sometimes")
    with pytest.warns(RuntimeWarning, match="OMNIWMR_OPT_HEAP='sometimes'"):
        keep_freed_memory.__wrapped__()
