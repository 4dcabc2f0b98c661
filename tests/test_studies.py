"""Design studies: the same points serially, on a process pool and on a Dask cluster; kill and resume."""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.planners.optimizer import optimize
from omniwmr_opt.problem import load_problem
from omniwmr_opt.studies.design import mount_study, pareto_study, run_study

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "tests" / "data" / "gravity_posture.yaml"
TIMING = {"solve_time_s"}


def numbers(table):
    """Every value of every point except wall-clock times."""
    return [{k: v for k, v in r.items() if k not in TIMING} for r in table.rows]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    study = mount_study(PROBLEM, x=(0.0, 0.2, 5), out=tmp_path_factory.mktemp("serial"))
    return run_study(study, workers=1, progress=False)


def test_serial_study_is_complete_and_physical(serial):
    grid = [r for r in serial.rows if r["label"] == "grid"]
    assert len(grid) == 5 and all(r["success"] for r in grid)
    # the free optimum is at least as good as every grid point (it may choose any of them)
    free = next(r for r in serial.rows if r["label"] == "free")
    assert free["objective"] <= min(r["objective"] for r in grid) + 1e-7
    np.testing.assert_allclose(sorted(r["mount_x"] for r in grid), np.linspace(0.0, 0.2, 5), atol=1e-12)


def test_chained_study_point_matches_a_cold_solve(serial):
    """A point reached along the warm chain is as good as the point solved on its own, with every basin:
    a chain stuck on the branch it came from measured 0.1362 at x = 0.1 m, where a cold solve gives 0.1206
    (a 13 % gap). Tolerance 0.5 % of the objective, the solver's own spread between starts being 0.02 %."""
    point = next(r for r in serial.rows if r["label"] == "grid" and abs(r["mount_x"] - 0.1) < 1e-9)
    problem = load_problem(PROBLEM).with_mount((point["mount_x"], point["mount_y"]))
    cold = optimize(problem, None, progress=False)  # the given path cannot reach from every mount: placed
    assert cold.success
    assert point["objective"] == pytest.approx(cold.objective, rel=5e-3)


def test_process_pool_gives_identical_points(serial, tmp_path):
    study = mount_study(PROBLEM, x=(0.0, 0.2, 5), out=tmp_path)
    pooled = run_study(study, workers=2, progress=False)
    assert numbers(pooled) == numbers(serial)
    lines = (tmp_path / "points.csv").read_text().splitlines()
    assert len(lines) == 1 + len(serial.rows)


def test_dask_local_cluster_gives_identical_points(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        study = mount_study(PROBLEM, x=(0.0, 0.2, 5), out=tmp_path)
        table = run_study(study, scheduler=cluster.scheduler_address, progress=False)
    assert numbers(table) == numbers(serial)


def test_killed_study_resumes_without_recomputing(serial, tmp_path):
    cmd = [sys.executable, "-m", "omniwmr_opt.cli", "study", "mount", str(PROBLEM), "--x", "0.0:0.2:5",
           "--workers", "1", "--out", str(tmp_path), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    store = tmp_path / "points" / "optimized"
    deadline = time.time() + 120
    while time.time() < deadline and len(list(store.glob("*.json"))) < 2:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    done = {p: p.stat().st_mtime_ns for p in store.glob("*.json")}
    assert 2 <= len(done) < 6, "the study should have been killed part-way"
    assert not (tmp_path / "points.csv").exists()  # no half-written table
    assert not list(tmp_path.glob("points/optimized/.*"))  # no half-written point either
    resumed = run_study(mount_study(PROBLEM, x=(0.0, 0.2, 5), out=tmp_path), workers=1, progress=False)
    # finished points were not recomputed, except where the propagation pass improved them, as it does
    # in the uninterrupted run
    propagated = {r["index"] for r in serial.rows if r.get("propagated")}
    kept = {p: t for p, t in done.items() if int(p.stem) not in propagated}
    assert {p: p.stat().st_mtime_ns for p in kept} == kept
    assert numbers(resumed) == numbers(serial)


def test_pareto_front_trades_joints_against_wheels(tmp_path):
    study = pareto_study(ROOT / "problems" / "case1_straight_440.yaml", 3, out=tmp_path)
    table = run_study(study, workers=1, progress=False)
    rows = table.select("optimized", success_only=True)
    assert len(rows) == 3
    joints = [r["peak_joint_norm"] for r in rows]
    wheels = [r["peak_wheel_norm"] for r in rows]
    # more weight on the joints never makes their peak worse, nor the wheels' better (to solver tolerance)
    assert all(b <= a + 1e-4 for a, b in zip(joints, joints[1:]))
    assert all(b >= a - 1e-4 for a, b in zip(wheels, wheels[1:]))
    assert (tmp_path / "plots" / "pareto_front.png").stat().st_size > 0
    assert "w_J" in (tmp_path / "README.md").read_text()
    json.loads((tmp_path / "points" / "optimized" / "00000.json").read_text())
