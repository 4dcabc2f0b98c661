"""Throughput of the full coupled evaluation against Pinocchio's RNEA, measured in one run.

    python benchmarks/dynamics_throughput.py [--states 10000] [--repeat 5] [--no-record]

Ours: arm torques + wheel torques + wheel speeds + normal loads + planar and ground wrench + torch tip,
for all states in one mapped call, numpy in and numpy out (conversion included). Pinocchio: ``rnea``
(arm torques and planar force only) in a Python loop over the same states, the way a user calls it.
Each figure is the best of ``--repeat`` runs; the target is ours >= 3x Pinocchio's loop. Every run writes
its rows to ``benchmarks/results/`` (:mod:`record`), unless ``--no-record``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from omniwmr_opt.dynamics import evaluate_coupled
from omniwmr_opt.dynamics.batch import compiler_available
from omniwmr_opt.model import default_robot_model
from omniwmr_opt.urdf import robot_urdf

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import write_record  # noqa: E402


def best_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-record", action="store_true", help="do not write the run to benchmarks/results/")
    args = ap.parse_args()
    model = default_robot_model()
    mount = np.array(model.mount_offset)
    rng = np.random.default_rng(0)
    n = args.states
    lim = model.arm.position_limits
    q = np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(-np.pi, np.pi, n),
                         rng.uniform(lim[:, 0], lim[:, 1], (n, 5))])
    qd, qdd = rng.normal(size=(n, 8)), rng.normal(size=(n, 8))

    pm = pin.buildModelFromXML(robot_urdf(model, mount))
    pm.gravity.linear[:] = [0, 0, -model.gravity]
    data = pm.createData()
    q_pin = [np.concatenate([x[:2], [np.cos(x[2]), np.sin(x[2])], x[3:]]) for x in q]

    def pinocchio_loop():
        for k in range(n):
            pin.rnea(pm, data, q_pin[k], qd[k], qdd[k])

    variants = {
        "ours, CasADi VM (no compiler)": dict(compiled=False, threads=1),
        "ours, JIT-compiled, 1 thread": dict(compiled=True, threads=1),
        "ours, JIT-compiled, 2 threads": dict(compiled=True, threads=2),
    }
    for kw in variants.values():  # warm-up: JIT compilation and map construction are one-off costs
        evaluate_coupled(model, q, qd, qdd, mount, **kw)
    t_pin = best_time(pinocchio_loop, args.repeat)
    check = evaluate_coupled(model, q[:100], qd[:100], qdd[:100], mount)["tau_arm"]
    ref = np.array([pin.rnea(pm, data, q_pin[k], qd[k], qdd[k])[3:] for k in range(100)])
    header = (f"states: {n}; compiler available: {compiler_available()}; "
              f"max |tau_ours - tau_pinocchio| on 100 states: {np.abs(check - ref).max():.2e} N·m")
    print(header)
    print(f"{'evaluation':42s} {'samples/s':>12s} {'us/sample':>10s} {'ratio vs Pinocchio':>19s}")
    rows = [{"evaluation": "Pinocchio rnea, Python loop (arm + planar)", "samples_per_s": n / t_pin,
             "us_per_sample": t_pin / n * 1e6, "ratio_vs_pinocchio": 1.0}]
    for name, kw in variants.items():
        t = best_time(lambda kw=kw: evaluate_coupled(model, q, qd, qdd, mount, **kw), args.repeat)
        rows.append({"evaluation": name, "samples_per_s": n / t, "us_per_sample": t / n * 1e6, "ratio_vs_pinocchio": t_pin / t})
    for r in rows:
        print(f"{r['evaluation']:42s} {r['samples_per_s']:12.0f} {r['us_per_sample']:10.3f} {r['ratio_vs_pinocchio']:19.2f}")
    print("target: JIT-compiled, 1 thread >= 3.00x")
    if not args.no_record:
        write_record("dynamics_throughput", [{"title": f"{n} states, best of {args.repeat}", "rows": rows}],
                     [header, "target: JIT-compiled, 1 thread >= 3.00x"])


if __name__ == "__main__":
    main()
