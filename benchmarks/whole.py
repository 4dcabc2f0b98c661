"""``solve.py --whole``: what the user waits for, the whole ``omniwmr-opt solve`` process, per stage.

Each case runs the command-line entry point (``omniwmr_opt.cli.main``) in a fresh Python subprocess, once
with an empty cache folder (cold) and once more on the cache that run left (warm), this checkout and
``--against REV`` interleaved case by case. The process's wall time is taken from outside (interpreter
start-up and imports included). Inside, the worker times stages without any change to the package: an
import hook wraps, in each ``omniwmr_opt`` module as it is imported, the functions named in ``STAGES`` (by
name, so both revisions' layouts are covered) with a timer; a stage's time excludes the stages nested in it
(a solve's verification is "verification", not "solve"), and each ``omniwmr_opt`` module's import is
"import" (what it imports in turn included). Every call of ``solve_nlp`` / ``solve_job_nlp`` is also listed
with its label, iterations and time (the "each start's solve"). What no wrapped function covers (the CLI's
own code, printing, the multi-start's bookkeeping) is "other"; the difference between the outside wall time
and the worker's own clock is "startup" (interpreter, the benchmark's imports).

Nothing is imported ahead of the command: the CLI starts its workers while it imports (an up-front import
of every module it would load put the workers' start after all of it, 0.9 s on case 2). For the headline
case (case 2, N = 100, optimized) one more plain subprocess per revision and cache state (``python -c
'omniwmr_opt.cli.main()'``, no timers) checks that the timers cost nothing measurable.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from revision import ROOT, ROW, current_name, emit, package_env, revision_name, worktree

# function name (in any omniwmr_opt module, this revision's or REV's) -> stage
STAGES = {
    "load_problem": "load", "load_job": "load",
    "candidate_starts": "placement screen", "baseline_platform": "placement screen", "placements": "placement screen",
    "require_usable": "placement screen",
    "start_plan": "start plans", "initial_guess": "start plans", "job_guess": "start plans",
    "run_baseline": "baseline", "job_baseline": "baseline",
    "build_nlp": "NLP build", "build_job_nlp": "NLP build",
    "solve_nlp": "solve", "solve_job_nlp": "solve", "solve_in_processes": "solve",
    "verify": "verification", "verify_job": "verification", "diagnose": "verification", "diagnose_job": "verification",
    "limit_violations": "verification",
    "plan_summary": "summary", "job_summary": "summary",
    "write_results": "writing", "write_planner": "writing", "write_job_results": "writing", "resample": "writing",
    "resample_job": "writing",
    "plan_plots": "plots", "split_beside": "plots", "job_plan_plots": "plots", "comparison_plot": "plots",
    "plot_timeline": "plots",
    "animate_plans": "animation", "start_animation": "animation", "finish_animation": "animation",
    "write_plan_viewer": "viewer",
}
COMPILE_ENV = "OMNIWMR_OPT_COMPILE"  # compiled derivatives (planners/compiled.py; older revisions ignore it)
ORDER = ("startup", "import", "load", "placement screen", "baseline", "start plans", "NLP build", "solve",
         "verification", "summary", "writing", "plots", "animation", "viewer", "other")
SHORT = {"startup": "start", "import": "import", "load": "load", "placement screen": "screen", "baseline": "base",
         "start plans": "starts", "NLP build": "build", "solve": "solve", "verification": "verify",
         "summary": "summ", "writing": "write", "plots": "plots", "animation": "anim", "viewer": "viewer",
         "other": "other"}


def case_list(tmp: Path) -> list[dict]:
    """The measured commands. ``problem`` is relative to the revision's tree unless absolute."""
    case2 = (ROOT / "problems" / "case2_zigzag_offset.yaml").read_text()
    n100 = tmp / "case2_zigzag_offset.yaml"  # the same problem at 100 intervals (the CLI has no --nodes)
    n100.write_text(case2 + "solver:\n  nodes: 100\n")
    long_seam = ROOT / "benchmarks" / "problems" / "long_straight_10m.yaml"  # this checkout's file (REV may not have it)
    return [
        {"name": "case2-60", "title": "case 2, N = 60, --planner optimized",
         "args": ["problems/case2_zigzag_offset.yaml", "--planner", "optimized"]},
        {"name": "case2-100", "title": "case 2, N = 100, --planner optimized", "args": [str(n100), "--planner", "optimized"],
         "plain": True},
        {"name": "quickstart", "title": "quick start: case 2 (N = 60), both planners, animation",
         "args": ["problems/case2_zigzag_offset.yaml"]},
        {"name": "job", "title": "job bracket_four_fillets, --planner optimized",
         "args": ["problems/bracket_four_fillets.yaml", "--planner", "optimized"]},
        {"name": "long", "title": "long seam long_straight_10m (10 m, N = 300), --planner optimized",
         "args": [str(long_seam), "--planner", "optimized"], "warm": False},
    ]


def worker(argv: list[str]) -> None:
    """Run the CLI on ``argv`` with stage timers; emit one row. The timers are put in as each ``omniwmr_opt``
    module is imported (an import hook), so the CLI imports what it imports when it does: a module
    imported up front would move the command's own order (the workers it starts while it imports)."""
    started = time.perf_counter()
    import importlib.abc

    times = dict.fromkeys(ORDER, 0.0)
    solves: list[dict] = []
    builds: list[dict] = []  # each NLP build: its time, cache status and derivatives (compiled or vm)
    stack: list[float] = []  # time spent in nested stages of each open call

    def run_stage(stage, call):
        stack.append(0.0)
        t0 = time.perf_counter()
        try:
            result = call()
        finally:
            elapsed = time.perf_counter() - t0
            nested = stack.pop()
            times[stage] += elapsed - nested
            if stack:
                stack[-1] += elapsed
        return result, elapsed - nested

    def timed(fn, stage):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            result, own = run_stage(stage, lambda: fn(*args, **kwargs))
            if stage == "solve":
                solves.append({"label": kwargs.get("label", ""), "time": own,
                               "iterations": getattr(result, "iterations", None),
                               "status": getattr(result, "status", None)})
            if stage == "NLP build" and isinstance(getattr(result, "functions", None), dict):
                builds.append({"time": own, "cache": getattr(result, "cache", None),
                               "derivatives": "compiled" if all(f.is_a("External") for f in result.functions.values()
                                                                if hasattr(f, "is_a"))
                               else "vm"})
            return result
        wrapper._stage_timer = True
        return wrapper

    class StageTimers(importlib.abc.MetaPathFinder):
        """Each ``omniwmr_opt`` module's import timed ("import"), then its functions named in ``STAGES``
        replaced by timed ones before any other module imports them."""

        def find_spec(self, fullname, path, target=None):
            if fullname.split(".")[0] != "omniwmr_opt":
                return None
            for finder in sys.meta_path:
                if finder is self or not hasattr(finder, "find_spec"):
                    continue
                spec = finder.find_spec(fullname, path, target)
                if spec is not None:
                    break
            else:
                return None
            if spec.loader is None or not hasattr(spec.loader, "exec_module"):  # a namespace package
                return spec
            execute = spec.loader.exec_module

            def exec_module(module):
                run_stage("import", lambda: execute(module))
                for name, value in list(vars(module).items()):
                    if name in STAGES and callable(value) and getattr(value, "__module__", None) == fullname:
                        setattr(module, name, timed(value, STAGES[name]))

            spec.loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, StageTimers())
    import omniwmr_opt.cli as cli

    sys.argv = ["omniwmr-opt", *argv]
    code = cli.main()  # as the script calls it (the collector frozen at the end)
    finished = time.perf_counter()
    times["other"] = (finished - started) - sum(v for k, v in times.items() if k not in ("other", "startup"))
    emit({"code": code, "inside": finished - started, "stages": times, "solves": solves, "builds": builds,
          "derivatives": "/".join(sorted({b["derivatives"] for b in builds})) or None})


def run_case(case: dict, tree: Path, cache: Path, out: Path, instrumented: bool = True, env: dict | None = None) -> dict:
    """One subprocess of the CLI on ``tree``'s package (``env`` added to the environment); its wall time,
    and the stages if instrumented."""
    env = package_env(tree, {**(env or {}), "OMNIWMR_OPT_CACHE": str(cache), "MPLBACKEND": "Agg"})
    argv = ["solve", *case["args"], "--out", str(out), "--quiet"]
    if instrumented:
        cmd = [sys.executable, str(Path(__file__).with_name("solve.py")), "--worker", "--whole", "--", *argv]
    else:
        cmd = [sys.executable, "-c", "import sys; from omniwmr_opt.cli import main; sys.exit(main())", *argv]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    row = {"wall": wall}
    if instrumented:
        found = [json.loads(line[len(ROW):]) for line in proc.stdout.splitlines() if line.startswith(ROW)]
        row.update(found[-1])
        row["stages"]["startup"] = wall - row["inside"]
    chosen = _chosen(out)
    if chosen:
        row.update(chosen)
    return row


def _chosen(out: Path) -> dict:
    """The optimized plan's objective and chosen start from the summary the run wrote."""
    path = out / "optimized" / "summary.json"
    if not path.is_file():
        return {}
    s = json.loads(path.read_text())
    chosen = next((r for r in s.get("starts", ()) if r.get("chosen")), {})
    solver = s.get("solver", {})
    return {"torque_objective": s.get("torque_objective"), "objective": chosen.get("objective", solver.get("objective")),
            "start": chosen.get("start"), "iterations": solver.get("iterations")}


def measure(rev: str | None, names: list[str] | None, repeat: int,
            modes: list[str] | None = None) -> tuple[list[dict], list[str]]:
    """Every case on this checkout (once per ``OMNIWMR_OPT_COMPILE`` mode in ``modes``, if given) and on
    ``rev``, interleaved; the rows and the sides' names (the first is the one the ratios divide by)."""
    here_name = f"this checkout ({current_name()})"
    rev_name = f"revision {revision_name(rev)}" if rev else None
    rows = []
    with tempfile.TemporaryDirectory(prefix="omniwmr-whole-") as tmp_s, \
            (worktree(rev) if rev else _nothing()) as rev_tree:
        tmp = Path(tmp_s)
        cases = [c for c in case_list(tmp) if names is None or c["name"] in names]
        sides = ([(f"{here_name} {COMPILE_ENV}={m}", ROOT, {COMPILE_ENV: m}) for m in modes] if modes
                 else [(here_name, ROOT, {})])
        sides += [(rev_name, rev_tree, {})] if rev else []
        for case in cases:
            for round_ in range(repeat):
                for label, tree, env in (sides if round_ % 2 == 0 else sides[::-1]):
                    for plain in ((False, True) if case.get("plain") else (False,)):
                        cache = Path(tempfile.mkdtemp(prefix="cache-", dir=tmp))
                        out = Path(tempfile.mkdtemp(prefix="out-", dir=tmp))
                        states = ("cold", "warm") if case.get("warm", True) else ("cold",)
                        for state in states:
                            # the next command comes after every background compile the last ones
                            # started has finished: a warm run finds its library (what a user's next
                            # solve of the structure finds), a cold one the cores free
                            waited = _wait_for_compiles(tmp)
                            r = run_case(case, tree, cache, out, instrumented=not plain, env=env)
                            r.update(case=case["name"], title=case["title"], side=label, state=state,
                                     plain=plain, round=round_, waited_for_compile=waited)
                            rows.append(r)
                            _print_row(r)
    return rows, [label for label, _, _ in sides]


def _wait_for_compiles(tmp: Path, limit: float = 600.0) -> float:
    """Seconds waited until no background compile holds a lock in any cache under ``tmp`` (at most
    ``limit``)."""
    t0 = time.perf_counter()
    while list(tmp.glob("cache-*/*/.compiling")) and time.perf_counter() - t0 < limit:
        time.sleep(0.5)
    return time.perf_counter() - t0


class _nothing:
    def __enter__(self):
        return None

    def __exit__(self, *exc):
        return False


def _print_row(r: dict) -> None:
    stages = r.get("stages")
    cells = " ".join(f"{SHORT[k]} {stages[k]:.2f}" for k in ORDER if stages and stages[k] >= 0.005) if stages else "(plain)"
    print(f"  {r['case']:10s} {r['side'][-40:]:40s} {r['state']:4s} wall {r['wall']:7.2f} s  {cells}"
          f"{'  derivatives ' + r['derivatives'] if r.get('derivatives') else ''}", flush=True)


def best(rows: list[dict], case: str, side: str, state: str, plain: bool = False) -> dict | None:
    found = [r for r in rows if r["case"] == case and r["side"] == side and r["state"] == state and r["plain"] == plain]
    return min(found, key=lambda r: r["wall"]) if found else None


def report(rows: list[dict], sides: list[str]) -> tuple[list[dict], list[str]]:
    """Tables: per case and side the fastest cold and warm walls and the cold run's stages; ratios."""
    lines = []
    cases = list(dict.fromkeys(r["case"] for r in rows))
    header = f"{'case':10s} {'side':28s} {'cold':>7s} {'warm':>7s} " + " ".join(f"{SHORT[k]:>6s}" for k in ORDER) + \
        "  solves (cold: s/iterations each)"
    print("\nwhole process, wall s (cold: empty cache; warm: the cache the cold run left); stages of the cold run")
    print(header)
    table = []
    for case in cases:
        for side in sides:
            cold, warm = best(rows, case, side, "cold"), best(rows, case, side, "warm")
            if cold is None:
                continue
            st = cold["stages"]
            solves = " ".join(f"{s['time']:.1f}/{s['iterations']}" for s in cold["solves"])
            print(f"{case:10s} {side[-28:]:28s} {cold['wall']:7.2f} {warm['wall'] if warm else float('nan'):7.2f} "
                  + " ".join(f"{st[k]:6.2f}" for k in ORDER) + f"  {solves}")
            table.append({"case": case, "side": side, "cold": cold["wall"], "warm": warm["wall"] if warm else None,
                          **{f"stage {k}": st[k] for k in ORDER}, "solves": len(cold["solves"]),
                          "iterations": sum(s["iterations"] or 0 for s in cold["solves"]),
                          "objective": cold.get("objective"), "torque_objective": cold.get("torque_objective"),
                          "start": cold.get("start"), "derivatives cold": cold.get("derivatives"),
                          "derivatives warm": warm.get("derivatives") if warm else None,
                          "waited for compile": warm.get("waited_for_compile") if warm else None})
            share = st["plots"] + st["animation"] + st["viewer"]
            if share > 0.05:
                line = (f"{case} [{side}]: plots + animation {share:.2f} s of {cold['wall']:.2f} s cold "
                        f"({share / cold['wall']:.0%}; animation {st['animation']:.2f} s, plots {st['plots']:.2f} s)")
                lines.append(line)
    for case in cases:
        for side in sides:
            for state in ("cold", "warm"):
                plain, timed = best(rows, case, side, state, True), best(rows, case, side, state)
                if plain and timed:
                    lines.append(f"{case} [{side}] {state}: plain CLI {plain['wall']:.2f} s, with stage timers "
                                 f"{timed['wall']:.2f} s")
    ratios = []
    first = sides[0]
    for other in sides[1:]:
        print(f"\nratios {other} / {first} (above 1: the first is faster)")
        for case in cases:
            r = {"case": case, "side": other, "over": first}
            for state in ("cold", "warm"):
                a, b = best(rows, case, other, state), best(rows, case, first, state)
                r[state] = a["wall"] / b["wall"] if a and b else None
            a, b = best(rows, case, other, "cold"), best(rows, case, first, "cold")
            r["objective other"], r["objective first"] = a.get("objective"), b.get("objective")
            r["start other"], r["start first"] = a.get("start"), b.get("start")
            rel = (abs(a["objective"] - b["objective"]) / abs(a["objective"])
                   if a.get("objective") is not None and b.get("objective") is not None else None)
            r["objective rel diff"] = rel
            ratios.append(r)
            line = (f"{case}: {other} / {first} whole process cold {r['cold']:.2f}"
                    + (f", warm {r['warm']:.2f}" if r["warm"] else "")
                    + (f"; objective rel diff {rel:.1e}, start {r['start other']} / {r['start first']}"
                       if rel is not None else ""))
            print(line)
            lines.append(line)
    for side in sides:  # issue 25: the long seam <= 5x case 2 at N = 100
        long_, c100 = best(rows, "long", side, "cold"), best(rows, "case2-100", side, "cold")
        if long_ and c100:
            line = f"[{side}] long seam / case 2 N = 100, cold whole process: {long_['wall'] / c100['wall']:.2f}"
            print(line)
            lines.append(line)
    for line in lines:
        if "plain CLI" in line or "plots + animation" in line:
            print(line)
    sections = [{"title": "whole process per case and side (fastest of the rounds; stages of the cold run)", "rows": table}]
    if ratios:
        sections.append({"title": "ratios of the whole process, each side over the first", "rows": ratios})
    flat = [{**{k: v for k, v in r.items() if k not in ("stages", "solves", "builds")},
             **{f"stage {k}": v for k, v in (r.get("stages") or {}).items()},
             "solves (s/iterations)": " ".join(f"{s['time']:.2f}/{s['iterations']}" for s in r.get("solves", ()))}
            for r in rows]
    sections.append({"title": "every run (stages flattened)", "rows": flat})
    return sections, lines
