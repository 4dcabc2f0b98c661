"""Every shipped problem's chosen plan, this checkout beside another revision: objective and start.

    python benchmarks/objectives.py --against REV [--problems problems/case2_zigzag_offset.yaml ...]

For each ``problems/*.yaml`` (a seam or a job, this checkout's file) it runs the whole command, ``solve FILE
--planner optimized`` in a fresh subprocess on an empty cache folder, with this checkout's package and with
REV's (a temporary ``git worktree``), and lists the chosen start, its NLP objective, the verified torque
objective (where REV's summary has it) and the peaks |τ|/τ_max of the joints and the wheels from the
``summary.json`` each wrote, and their relative differences. Issue 25 asks that the speed
work keep every chosen plan: this is the list it asks for. A problem REV cannot solve (its schema did not
know a key yet, or the arm it names) is listed with the last line of REV's error. The derivatives are the
VM's on both sides (``OMNIWMR_OPT_COMPILE=off``: the compiled library gives the VM's numbers, and no
compile runs beside the next problem). The time is not a measurement here (the runs are not interleaved);
``solve.py --whole`` is.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from record import write_record  # noqa: E402
from revision import ROOT, current_name, package_env, revision_name, worktree  # noqa: E402

ENV = {"OMNIWMR_OPT_COMPILE": "off", "MPLBACKEND": "Agg"}


def solve_problem(problem: Path, tree: Path, folder: Path) -> dict:
    """``solve problem --planner optimized`` with ``tree``'s package, cold cache in ``folder``: the chosen
    start, its objective, the torque objective, the wall time; or the error's last line."""
    env = package_env(tree, {**ENV, "OMNIWMR_OPT_CACHE": str(folder / "cache")})
    out = folder / "out"
    cmd = [sys.executable, "-c", "import sys; from omniwmr_opt.cli import main; sys.exit(main())",
           "solve", str(problem), "--planner", "optimized", "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
    row = {"problem": problem.name, "wall_s": time.perf_counter() - t0}
    summary = out / "optimized" / "summary.json"
    if proc.returncode != 0 or not summary.is_file():
        lines = [ln for ln in (proc.stderr or proc.stdout).strip().splitlines() if ln.strip()]
        return {**row, "error": lines[-1][:300] if lines else f"exit status {proc.returncode}"}
    s = json.loads(summary.read_text())
    chosen = next((r for r in s.get("starts", ()) if r.get("chosen")), {})
    start = chosen.get("start", s.get("start"))
    if isinstance(start, dict):  # a job: each seam's chosen start
        start = ", ".join(next((r.get("start") for r in seam.get("starts", ()) if r.get("chosen")), "?")
                          for seam in start.get("seams", ())) or start.get("from")
    return {**row, "start": start, "objective": chosen.get("objective", s.get("solver", {}).get("objective")),
            "torque_objective": s.get("torque_objective"), "peak_joint": s.get("peak_joint_torque_normalized"),
            "peak_wheel": s.get("peak_wheel_torque_normalized"), "iterations": s.get("solver", {}).get("iterations")}


def relative(a, b) -> float | None:
    """(a - b) / |b|; 0 when both are 0; None when either is missing, or only b is 0."""
    if a is None or b is None:
        return None
    if b == 0:
        return 0.0 if a == 0 else None
    return (a - b) / abs(b)


def _g(value, digits: int = 8) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def _e(value) -> str:
    return "-" if value is None else f"{value:+.2e}"


def compare(here: dict, there: dict) -> str:
    """One line: the problem, both sides' chosen start and objectives, the relative differences."""
    name = here["problem"]
    if "error" in here:
        return f"{name}: this checkout failed: {here['error']}"
    if "error" in there:
        return f"{name}: start {here['start']}, objective {_g(here['objective'])} (torque {_g(here['torque_objective'], 6)}); " \
               f"REV: no plan ({there['error']})"
    same = "same start" if here["start"] == there["start"] else f"start {there['start']} at REV"
    line = f"{name}: start {here['start']} ({same})"
    for key, label, digits in (("objective", "objective", 8), ("torque_objective", "torque objective", 6),
                               ("peak_joint", "joint peak", 5), ("peak_wheel", "wheel peak", 5)):
        line += (f", {label} {_g(here[key], digits)} against {_g(there[key], digits)}"
                 f" (rel {_e(relative(here[key], there[key]))})")
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--against", required=True, help="git revision to solve the same problems with")
    ap.add_argument("--problems", nargs="+", type=Path, help="problem files (default: every problems/*.yaml)")
    ap.add_argument("--no-record", action="store_true", help="do not write the run to benchmarks/results/")
    args = ap.parse_args()
    problems = [p.resolve() for p in args.problems] if args.problems else sorted((ROOT / "problems").glob("*.yaml"))
    here_name, rev_name = f"this checkout ({current_name()})", f"revision {revision_name(args.against)}"
    rows_here, rows_rev, summary = [], [], []
    with tempfile.TemporaryDirectory(prefix="omniwmr-objectives-") as tmp, worktree(args.against) as rev_tree:
        for k, problem in enumerate(problems):
            here = solve_problem(problem, ROOT, Path(tmp) / f"here-{k}")
            there = solve_problem(problem, rev_tree, Path(tmp) / f"rev-{k}")
            rows_here.append(here)
            rows_rev.append(there)
            line = compare(here, there).replace("REV", rev_name)
            summary.append(line)
            print(line, flush=True)
    if not args.no_record:
        path = write_record("objectives", [{"title": here_name, "rows": rows_here}, {"title": rev_name, "rows": rows_rev}],
                            summary)
        print(f"record: {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
