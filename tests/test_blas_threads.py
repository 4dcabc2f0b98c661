"""A process that runs IPOPT computes on one BLAS thread (planners/blas.py), unless the user's
$OPENBLAS_NUM_THREADS says otherwise; the numbers are the same whatever the number of threads."""

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.planners.blas import THREADS_ENV, USER_ENV, casadi_openblas

ROOT = Path(__file__).resolve().parents[1]

# one process: the thread count of CasADi's OpenBLAS before and after the first IPOPT solver is made, and a
# dense MUMPS solve (its fronts large enough for OpenBLAS to split them over threads) on 1 and on 2 threads
CHILD = """
import ctypes, json, os, sys
import casadi as ca
import numpy as np
from omniwmr_opt.planners.blas import casadi_openblas
from omniwmr_opt.planners.nlp import ipopt_solver

early = ca.Linsol("early", "mumps", ca.Sparsity.dense(2, 2))  # CasADi's OpenBLAS loaded first, by a plugin
lib = casadi_openblas()
lib.openblas_get_num_threads.restype = ctypes.c_int
before = lib.openblas_get_num_threads()
x, p = ca.SX.sym("x"), ca.SX.sym("p", 0)
lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g")
functions = {"nlp": ca.Function("nlp", [x, p], [(x - 2) ** 2, x], ["x", "p"], ["f", "g"]),
             "grad_f": ca.Function("nlp_grad_f", [x, p], [(x - 2) ** 2, 2 * (x - 2)], ["x", "p"], ["f", "grad_f_x"]),
             "jac_g": ca.Function("nlp_jac_g", [x, p], [x, ca.SX(1)], ["x", "p"], ["g", "jac_g_x"]),
             "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [2 * lam_f], ["x", "p", "lam_f", "lam_g"],
                                     ["triu_hess_gamma_x_x"])}
solver, _ = ipopt_solver("probe", functions, 1, [0.0], [1.0], 20, {"print_level": 0, "sb": "yes"})
assert abs(float(solver(x0=0.5, lbg=0.0, ubg=1.0)["x"]) - 1.0) < 1e-6  # a working solver, on one thread
after = lib.openblas_get_num_threads()
rng = np.random.default_rng(3)
n = 600
a = rng.standard_normal((n, n)) + n * np.eye(n)
b = rng.standard_normal((n, 4))
solutions = []
maps = open("/proc/self/maps").read().splitlines() if os.path.exists("/proc/self/maps") else []
copies = sorted({line.split()[-1] for line in maps if "casadi-tp-openblas" in line})
for threads in (1, 2):
    lib.openblas_set_num_threads(threads)
    solver = ca.Linsol("dense", "mumps", ca.Sparsity.dense(n, n))
    solutions.append(np.array(solver.solve(ca.DM(a), ca.DM(b))))
np.save(sys.argv[1], np.stack(solutions))
print(json.dumps({"before": before, "after": after, "copies": len(copies)}))
"""


def _child(tmp_path: Path, threads: str | None) -> tuple[dict, np.ndarray]:
    out = tmp_path / f"x_{threads}.npy"
    env = {k: v for k, v in os.environ.items() if k not in USER_ENV}
    if threads is not None:
        env[THREADS_ENV] = threads
    done = subprocess.run([sys.executable, "-c", CHILD, str(out)], cwd=ROOT, env=env, capture_output=True, text=True,
                          check=True)
    report = next(line for line in reversed(done.stdout.splitlines()) if line.startswith("{"))
    return json.loads(report), np.load(out)


pytestmark = pytest.mark.skipif(casadi_openblas() is None, reason="this CasADi ships no OpenBLAS")


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2 if hasattr(os, "sched_getaffinity") else True,
                    reason="OpenBLAS starts one thread on one core anyway")
def test_one_thread_unless_the_user_says_otherwise_and_the_same_numbers(tmp_path):
    own, x = _child(tmp_path, None)
    assert own["before"] >= 2  # OpenBLAS's own default: a thread per core
    assert own["after"] == 1
    if platform.system() == "Linux":  # the copy the plugin loaded was set, not a second one
        assert own["copies"] == 1
    # the same solve on 1 and 2 threads: the same bits (MUMPS's fronts of a dense 600 x 600 matrix are split)
    np.testing.assert_array_equal(x[0], x[1])
    users, _ = _child(tmp_path, "2")
    assert (users["before"], users["after"]) == (2, 2)
