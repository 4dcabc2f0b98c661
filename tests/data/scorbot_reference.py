"""Write ``scorbot_reference.npz``: the SCORBOT's coupled dynamics at seeded random states.

Run once on the revision *before* the generic-chain change (main at 4283d52) and committed with its
output, so that ``tests/test_urdf_arm_scorbot_unchanged.py`` can check that the SCORBOT, now one arm
among others, gives the same numbers: ``.venv/bin/python tests/data/scorbot_reference.py``.
"""

from pathlib import Path

import numpy as np

from omniwmr_opt.dynamics import arm_skeletons, dynamics_functions, evaluate_coupled, tool_poses
from omniwmr_opt.model import default_robot_model
from omniwmr_opt.urdf import robot_urdf

OUT = Path(__file__).with_name("scorbot_reference.npz")
SEED = 24
N = 40


def states(rng, model, n):
    lim = model.arm.position_limits
    q = np.empty((n, 8))
    q[:, 0:2] = rng.uniform(-3, 3, (n, 2))
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)
    q[:, 3:] = rng.uniform(lim[:, 0], lim[:, 1], (n, 5))
    return q, rng.normal(0, 1, (n, 8)), rng.normal(0, 2, (n, 8))


def reference(model, q, qd, qdd, mount) -> dict[str, np.ndarray]:
    """Every numeric output the planners read, for states (N, 8) and mounts (N, 2)."""
    out = {f"coupled.{k}": v for k, v in evaluate_coupled(model, q, qd, qdd, mount, compiled=False).items()}
    out.update({f"coupled_jit.{k}": v for k, v in evaluate_coupled(model, q, qd, qdd, mount, compiled=True).items()})
    tcp, axis = tool_poses(model, q, mount)
    out["tool_pose.tcp"], out["tool_pose.axis"] = tcp, axis
    out["skeleton"] = arm_skeletons(model, q, mount)
    fns = dynamics_functions(model)
    rows = {}
    for k in range(len(q)):
        args4 = (q[k], qd[k], qdd[k], mount[k])
        named = {
            "generalized_forces": fns.generalized_forces(*args4),
            "tool_jacobian": fns.tool_jacobian(q[k], mount[k]),
            "mass_matrix": fns.mass_matrix(q[k], mount[k]),
            "energy": fns.energy(q[k], qd[k], mount[k]),
            "centre_of_mass": fns.centre_of_mass(q[k], mount[k]),
            "wheel_parts": fns.wheel_parts(*args4),
            "bare_platform": fns.bare_platform(q[k], qd[k], qdd[k]),
            "decomposition": fns.decomposition(*args4),
        }
        named.update({f"terms.{t}": f(q[k], qd[k], mount[k]) for t, f in fns.terms.items()})
        for name, res in named.items():
            res = res if isinstance(res, (tuple, list)) else [res]
            for j, r in enumerate(res):
                rows.setdefault(f"{name}.{j}", []).append(np.asarray(r, float).ravel())
    out.update({k: np.array(v) for k, v in rows.items()})
    return out


def inputs():
    model = default_robot_model()
    rng = np.random.default_rng(SEED)
    q, qd, qdd = states(rng, model, N)
    mount = rng.uniform([-0.22, -0.15], [0.22, 0.15], (N, 2))
    return model, q, qd, qdd, mount


if __name__ == "__main__":
    model, q, qd, qdd, mount = inputs()
    np.savez_compressed(OUT, q=q, qd=qd, qdd=qdd, mount=mount, urdf=np.array(robot_urdf(model)),
                        **reference(model, q, qd, qdd, mount))
    print(f"wrote {OUT}")
