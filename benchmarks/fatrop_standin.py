"""A stand-in for the stage-structured collocation NLP, solved by IPOPT + MUMPS and by fatrop (decision 0023).

    python benchmarks/fatrop_standin.py [N]

The stage sizes of case 2's Hermite-Simpson NLP with the mount and the peak variables carried as stage
states: 37 states (q, v, a of 8 axes and 13 carried), 24 controls, 40 nonlinear inequality rows per
stage; random smooth dynamics (not the robot's). Both solvers get the same ``casadi.Opti`` problem; the
solve's CPU time (without the set-up), its iterations and the share of the function evaluations are
printed, two rounds. A proxy for the linear algebra per iteration, not a trial on our NLP.
"""

from __future__ import annotations

import sys

import casadi as ca
import numpy as np

NX, NU, NI = 37, 24, 40


def problem(n: int, solver: str) -> ca.Opti:
    rng = np.random.default_rng(0)
    a, b = ca.DM(0.1 * rng.standard_normal((NX, NX))), ca.DM(0.1 * rng.standard_normal((NX, NU)))
    c, d = ca.DM(rng.standard_normal((NI, NX))), ca.DM(rng.standard_normal((NI, NU)))
    xs, us = ca.MX.sym("x", NX), ca.MX.sym("u", NU)
    step = ca.Function("F", [xs, us], [xs + 0.05 * (a @ xs + b @ us + 0.1 * ca.sin(xs))]).expand()
    path = ca.Function("H", [xs, us], [c @ ca.sin(xs) + d @ us + 0.2 * ca.sumsqr(us)]).expand()
    opti = ca.Opti()
    x = [opti.variable(NX)]
    u = []
    opti.subject_to(x[0] == np.linspace(0.5, -0.5, NX))
    for k in range(n):  # stage order: x_k, u_k, then x_{k+1} (what fatrop's structure detection reads)
        u.append(opti.variable(NU))
        x.append(opti.variable(NX))
        opti.subject_to(x[k + 1] == step(x[k], u[k]))
        opti.subject_to(opti.bounded(-3, path(x[k], u[k]), 3))
        opti.subject_to(opti.bounded(-1, u[k], 1))
    opti.minimize(sum(ca.sumsqr(x[k]) + 0.1 * ca.sumsqr(u[k]) for k in range(n)) + ca.sumsqr(x[n]))
    common = {"expand": True, "print_time": False, "record_time": True}
    if solver == "fatrop":
        opti.solver("fatrop", {**common, "structure_detection": "auto", "fatrop": {"print_level": 0, "tol": 1e-6}})
    else:
        opti.solver("ipopt", common, {"print_level": 0, "sb": "yes", "tol": 1e-6, "mumps_pivot_order": 2})
    return opti


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    for _ in range(2):
        for solver in ("ipopt", "fatrop"):
            stats = problem(n, solver).solve().stats()
            it, cpu = stats["iter_count"], stats["t_proc_total"]
            functions = sum(v for k, v in stats.items() if k.startswith("t_proc_nlp_"))
            print(f"N = {n} {solver:6s} {it:3d} iterations: CPU {cpu:.3f} s ({1e3 * cpu / it:.1f} ms per iteration), "
                  f"functions {functions:.3f} s")


if __name__ == "__main__":
    main()
