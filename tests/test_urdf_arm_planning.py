"""Planning with an arm from its URDF: a 6-axis (UR5) and a 7-axis (Panda) arm weld case 2b's seam from a
problem file alone, the paper's baseline and the optimizer; the reach rows of the NLP against the reach
measure they stand for."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from omniwmr_opt.dynamics import reach_margin
from omniwmr_opt.planners.nlp import reach_rows
from omniwmr_opt.planners.phases import single_job
from omniwmr_opt.problem import load_problem, problem_from_dict, read_yaml_mapping

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def coarse(name: str, nodes: int = 36):
    """The shipped problem on a coarse grid (CI), its path given as the only start."""
    path = PROBLEMS / f"{name}.yaml"
    data = read_yaml_mapping(path)
    data.setdefault("solver", {}).update(nodes=nodes, starts=["given"])  # placements: test_urdf_arm_placement.py
    data["baseline"] = {"knots": 21}
    data["output"] = {"plots": False}
    return problem_from_dict(data, path)


@pytest.mark.parametrize("name, joints", [("ur5_zigzag", 6), ("panda_zigzag", 7)])
def test_an_arm_from_its_urdf_welds_the_seam_from_its_problem_file(name, joints):
    """Baseline and optimizer from the file alone: every joint in the plan table, the optimized torch within
    0.1 mm of the seam on the verification grid (10x finer than the nodes), no limit violated by either,
    and the optimized largest joint peak below the baseline's."""
    from omniwmr_opt.solve import plan_problem

    problem = coarse(name)
    assert problem.model.arm.n_joints == joints
    results = plan_problem(problem, "both", progress=False)
    base, opt = results["baseline"].summary, results["optimized"].summary
    assert results["optimized"].plan.q.shape[1] == 3 + joints
    assert opt["solver"]["status"] == "Solve_Succeeded"
    assert opt["seam_error_m"]["max"] <= 1e-4
    assert not base["limit_violations"] and not opt["limit_violations"]
    assert opt["peak_joint_torque_normalized"] < base["peak_joint_torque_normalized"]
    assert opt["baseline_check"]["holds"]


@pytest.mark.parametrize("name", ["ur5_zigzag", "panda_zigzag"])
def test_reach_rows_hold_exactly_where_the_reach_measure_clears_the_margin(name, rng):
    """The NLP's reach rows (leading principal minors of J Jᵀ − m² I) are all ≥ 0 exactly where the smallest
    singular value of the tip Jacobian is ≥ m, on random postures within the joint limits, with m set to
    each posture's own measure scaled by 0.9 and 1.1 (so both sides are tried, near the boundary)."""
    problem = load_problem(PROBLEMS / f"{name}.yaml")
    model = problem.model
    n = model.arm.n_joints
    lo, hi = np.maximum(model.arm.position_limits[:, 0], -np.pi), np.minimum(model.arm.position_limits[:, 1], np.pi)
    q_sym = ca.SX.sym("q", 3 + n)
    from omniwmr_opt.dynamics.rigid_body import tool_pose

    tip, _ = tool_pose(model, q_sym, ca.DM(problem.mount_offset))
    for factor in (0.9, 1.1):
        for q_arm in rng.uniform(lo, hi, (20, n)):
            sigma = float(reach_margin(model, q_arm)[0])
            margin = factor * sigma
            limits = problem.limits.__class__(**{**vars(problem.limits), "reach_margin": margin})
            job = single_job(problem.__class__(**{**vars(problem), "limits": limits}))
            rows = ca.Function("rows", [q_sym], [reach_rows(job, tip, q_sym)])
            value = np.asarray(rows(np.concatenate([[0.3, -0.2, 0.4], q_arm]))).ravel()
            assert bool(np.all(value >= 0)) == (factor < 1), (factor, sigma, value)
