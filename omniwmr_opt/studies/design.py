"""Mounting-position design studies: grid sweeps of the mount offset and joint/wheel weight sweeps
(Pareto fronts): the ``mount`` and ``pareto`` study kinds of the engine (:mod:`.engine`); speed studies
(:mod:`.speed`) are another kind run by the same :func:`run_study`. The Python API
behind ``omniwmr-opt study``; the same from a notebook:

>>> study = mount_study("problems/case2_zigzag_offset.yaml", x=(-0.2, 0.2, 9))
>>> table = run_study(study, workers=2)
>>> table.best("peak_wheel_norm")["mount_x"]
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import OmniWMRError
from ..problem import load_job
from ..report.output import atomic_directory
from .engine import (CRITERIA, Study, StudyKind, StudyPoint, StudyTable, Task, load_arrays, point_files, register_kind,
                     run_study, store_row, store_solution, stored_row, stored_solution, tried_seeds, worker_context)
from .points import solve_baseline, solve_optimized
from .propagation import INVARIANCE_TOLERANCE, Q1_STOP_MARGIN_DEG, propagate, propagate_point


def parse_range(text: str, name: str) -> tuple[float, float, int]:
    """``A:B:N`` → (A, B, N) (m); one value ``A`` → (A, A, 1)."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return float(parts[0]), float(parts[0]), 1
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise ValueError(f"--{name} expects A:B:N (from, to, count), got {text!r}") from None
    if n < 1 or (n > 1 and not b > a):
        raise ValueError(f"--{name} {text!r}: need N >= 1 and B > A")
    return a, b, n


def mount_study(problem_path: str | Path, x=(0.0, 0.0, 1), y=None, planner: str = "optimized",
                out: str | Path | None = None, starts: str = "auto") -> Study:
    """Mount-offset grid x × y (each (from, to, count), m, platform frame); default y: the problem's.

    Points are ordered serpentine (x forward on even rows, backward on odd) so that each warm-starts
    from a neighbour. A job of several seams: every chain begins from each seam optimized alone in the
    best of its basins (``starts`` single: no basin propagation, which moves one seam's basins)."""
    job = load_job(problem_path)
    problem = job.seams[0]
    xs = np.linspace(*x[:2], int(x[2]))
    ys = np.linspace(*y[:2], int(y[2])) if y is not None else np.array([problem.mount_offset[1]])
    b = problem.mount_bounds
    for vals, (lo, hi), axis in ((xs, b[0], "x"), (ys, b[1], "y")):
        if vals.min() < lo - 1e-12 or vals.max() > hi + 1e-12:
            raise ValueError(f"mount {axis} range [{vals.min()}, {vals.max()}] m leaves the deck bounds [{lo}, {hi}] m")
    points, k = [], 0
    for j, yv in enumerate(ys):
        for xv in (xs if j % 2 == 0 else xs[::-1]):
            points.append(StudyPoint(k, (float(xv), float(yv)), None, "grid"))
            k += 1
    planners = ("baseline", "optimized") if planner == "both" else (planner,)
    out = Path(out) if out is not None else Path("results") / job.name / "study_mount"
    if starts not in ("auto", "single"):
        raise ValueError(f"--starts must be auto or single, got {starts!r}")
    starts = starts if job.single else "single"
    return Study(str(problem_path), "mount", tuple(points), planners, out, (xs, ys), starts)


def pareto_study(problem_path: str | Path, n_weights: int, out: str | Path | None = None) -> Study:
    """Joint weight w_J from 0.02 to 0.98 (wheels 1 − w_J) in ``n_weights`` steps, mount offset free."""
    problem = load_job(problem_path)
    if n_weights < 2:
        raise ValueError("--weights needs at least 2 values")
    wj = np.linspace(0.02, 0.98, n_weights)
    points = tuple(StudyPoint(i, None, (float(w), float(1 - w)), "pareto") for i, w in enumerate(wj))
    out = Path(out) if out is not None else Path("results") / problem.name / "study_pareto"
    return Study(str(problem_path), "pareto", points, ("optimized",), out)


def solve_chain(task: Task) -> list[dict]:
    """A mount or Pareto study's task (in this process): its points solved in sequence, each warm from the
    one before, and stored as it is done; with seeds, its one point re-solved from them (basin
    propagation). Returns the task's rows."""
    store = Path(task.store)
    store.mkdir(parents=True, exist_ok=True)
    if task.seeds:
        return [propagate_point(task, store)]
    stored = [stored_row(store, p.index) for p in task.points]
    if all(r is not None for r in stored):  # nothing left to solve: no NLP to build
        return stored
    problem, base, nlp = worker_context(task.problem_path)
    rows, previous, basin = [], None, None
    for point, done in zip(task.points, stored):
        json_path, npz_path = point_files(store, point.index)
        if done is not None:
            rows.append(done)
            if task.planner == "optimized" and npz_path.exists():
                previous, basin = stored_solution(load_arrays(npz_path), nlp), done.get("basin")
            continue
        # None (an empty cell) where a value does not apply; NaN would not compare equal to itself
        base_row = {"index": point.index, "label": point.label,
                    "mount_x": None if point.mount is None else point.mount[0],
                    "mount_y": None if point.mount is None else point.mount[1],
                    "w_joints": None if point.weights is None else point.weights[0],
                    "w_wheels": None if point.weights is None else point.weights[1]}
        if task.planner == "baseline":
            row = {**base_row, **solve_baseline(problem, point)[0]}
        else:
            try:
                result, sol, basin = solve_optimized(problem, base, nlp, point, previous, basin, task.starts)
            except OmniWMRError as exc:  # no start reaches the seam from this mount: a point of the study all the same
                result, sol = {"status": "infeasible", "success": False, "iterations": 0, "solve_time_s": 0.0,
                               "objective": None, "message": str(exc)[:300]}, None
            row = {**base_row, **result}
            if sol is not None:
                row.update(mount_x=float(sol.mount_offset[0]), mount_y=float(sol.mount_offset[1]))
            # a failed solve is a poor start for its neighbour: restart the chain cold
            previous = sol if sol is not None and sol.success else None
            if previous is not None:
                store_solution(npz_path, sol)
        rows.append(store_row(json_path, row))
    return rows


def mirrored_pairs(table: StudyTable, limits_q1, planner: str = "optimized") -> list[dict]:
    """Mount-study points whose mirror (−x, −y) is also on the grid: turning the platform by 180° maps one
    onto the other with the same arm-base path in the world, so their joint peaks must agree — where the
    better plan turned round keeps the base joint within its stops ``limits_q1`` (rad, (low, high)): the
    ±155° stops are not symmetric about a turned platform."""
    grid = [r for r in table.select(planner, success_only=True) if r.get("label") == "grid"]
    pairs = []
    for a in grid:
        if a["mount_x"] < -1e-9 or (abs(a["mount_x"]) <= 1e-9 and a["mount_y"] <= 1e-9):
            continue
        b = next((r for r in grid if abs(r["mount_x"] + a["mount_x"]) < 1e-9 and abs(r["mount_y"] + a["mount_y"]) < 1e-9),
                 None)
        if b is None:
            continue
        pa, pb = a["peak_joint_norm"], b["peak_joint_norm"]
        worse = a if pa > pb else b
        diff = abs(pa - pb) / min(pa, pb)
        # the symmetry holds only where the better plan, turned round, keeps its base joint inside the
        # stops (its q1 shifted by 180° either way); where it does not, the worse point must be at least as
        # good as a solve from that turned-round plan (which IPOPT repairs at the stop)
        better = b if worse is a else a
        stops = np.rad2deg(limits_q1)
        image_fits = any(stops[0] <= better["q1_min_deg"] + shift and better["q1_max_deg"] + shift <= stops[1]
                         for shift in (-180.0, 180.0))
        tried = worse.get("mirror_attempt") or {}
        from_mirror = str(worse.get("start", "")).startswith("mirrored from")
        at_stop = worse["q1_stop_margin_deg"] < Q1_STOP_MARGIN_DEG
        verified = at_stop or from_mirror or (tried.get("peak_joint_norm") is not None and
                                              worse["peak_joint_norm"] <= tried["peak_joint_norm"] * (1 + INVARIANCE_TOLERANCE))
        verdict = ("agree" if diff <= INVARIANCE_TOLERANCE else "q1 stop" if not image_fits and verified
                   else "DISAGREE")
        pairs.append({"mount": (a["mount_x"], a["mount_y"]), "peak": pa, "mirror_peak": pb, "difference": diff,
                      "q1_stop": not image_fits, "mirror_attempt_peak": tried.get("peak_joint_norm"),
                      "from_mirror": from_mirror, "verdict": verdict})
    return pairs


def basin_family(row: dict) -> tuple[str, int]:
    """The family of basins a free mount connects, of a study row: its workpiece side and its mean heading's
    axis (0: front/rear, 1: left/right; with the mount free, turning the platform round is the mount
    mirrored)."""
    return str(row.get("basin") or "").split(" ")[0], int(round(float(row.get("heading_deg", 0.0)) / 90.0)) % 2


def _free_optimum(study: Study, rows, run) -> list[dict]:
    """The optimizer's own choice of mount (for the heat maps): the mount freed, warm, from the best grid
    point of each family of basins the grid holds (the best point overall need not be in the basin of the free
    optimum: a side mount on case 2 frees to a lower peak than the best front mount), on the study's
    workers, which have the NLP built already. The best is labelled ``free``, the others ``free-start``."""
    ok = [r for r in rows if r["planner"] == "optimized" and r.get("success") and r.get("label") == "grid"]
    if not ok:
        return []
    # one polish per family of basins a free mount can connect (basin_family), not per basin;
    # why: docs/decisions/0011-free-mount-polish.md
    best_per_family = {}
    for r in sorted(ok, key=lambda r: r["objective"]):
        best_per_family.setdefault(basin_family(r), r)
    seeds = list(best_per_family.values())
    store = study.out / "points" / "optimized"
    tasks = []
    for k, r in enumerate(sorted(seeds, key=lambda r: r["index"])):
        seed = next(p for p in study.points if p.index == r["index"])
        # warm from the family's best point only ("single": no cold start from the basin screened best at
        # the free mount as well, since the families already cover the basins;
        # why: docs/decisions/0011-free-mount-polish.md)
        tasks.append(Task(study.problem_path, "optimized", (seed, StudyPoint(len(study.points) + k, None, None, "free")),
                          str(store), "single", kind=study.kind))
    free_indices = {t.points[1].index for t in tasks}
    found = [r for r in run(tasks, progress=False) if r["index"] in free_indices]
    solved = [r for r in found if r.get("success")]
    chosen = min(solved, key=lambda r: r["objective"])["index"] if solved else None
    return [{"planner": "optimized", **r, "label": "free" if r["index"] == chosen else "free-start"} for r in found]


def _plots(study: Study, table: StudyTable, directory: Path) -> list[str]:
    from ..report.figures import plt, save_figure

    names = []
    if study.kind == "pareto":
        rows = table.select("optimized", success_only=True)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        xj = [100 * r["peak_joint_norm"] for r in rows]
        yw = [100 * r["peak_wheel_norm"] for r in rows]
        ax.plot(xj, yw, "o-")
        for r, a, b in zip(rows, xj, yw):
            ax.annotate(f"w_J={r['w_joints']:.2f}", (a, b), fontsize=7, textcoords="offset points", xytext=(4, 4))
        ax.set_xlabel("largest joint torque peak [% of limit]")
        ax.set_ylabel("largest wheel torque peak [% of limit]")
        ax.set_title("Pareto front, mount offset free")
        ax.grid(alpha=0.3)
        save_figure(fig, directory / "pareto_front.png")
        return ["pareto_front.png"]

    xs, ys = study.grid
    free = [r for r in table.select("optimized", success_only=True) if r.get("label") == "free"]
    metrics = (("peak_joint_norm", "largest joint peak [% of limit]", 100.0),
               ("peak_wheel_norm", "largest wheel peak [% of limit]", 100.0),
               ("min_normal_load_N", "smallest wheel normal load [N]", 1.0))
    for planner in study.planners:
        rows = [r for r in table.select(planner) if r.get("label") == "grid"]
        if len(ys) == 1:
            fig, axes = plt.subplots(len(metrics), 1, figsize=(6.5, 7), sharex=True)
            order = np.argsort([r["mount_x"] for r in rows])
            mx = np.array([rows[i]["mount_x"] for i in order])
            for ax, (col, label, scale) in zip(axes, metrics):
                vals = np.array([rows[i].get(col, np.nan) if rows[i].get("success") else np.nan for i in order], float)
                ax.plot(mx, scale * vals, "o-", label=planner)
                if col != "min_normal_load_N":
                    per = ("q2", "q3") if col == "peak_joint_norm" else ("FL", "FR", "RL", "RR")
                    for a in per:
                        ax.plot(mx, 100 * np.array([rows[i].get(f"peak_{a}_norm", np.nan) for i in order], float),
                                ":", lw=1, label=a)
                ax.set_ylabel(label, fontsize=8)
                ax.grid(alpha=0.3)
                ax.legend(fontsize=7, ncol=3)
                if free and planner == "optimized":
                    ax.axvline(free[0]["mount_x"], color="r", ls="--", lw=1)
            axes[-1].set_xlabel("mount offset x [m] (platform frame; red: optimizer's free choice)")
            axes[0].set_title(f"{Path(study.problem_path).stem}: peaks vs mount offset ({planner})")
            name = f"peaks_vs_offset_{planner}.png"
        else:
            fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4.2))
            for ax, (col, label, scale) in zip(axes, metrics):
                grid = np.full((len(ys), len(xs)), np.nan)
                for r in rows:
                    if r.get("success"):
                        i = int(np.argmin(np.abs(ys - r["mount_y"])))
                        j = int(np.argmin(np.abs(xs - r["mount_x"])))
                        grid[i, j] = scale * r[col]
                dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.01
                dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.01
                im = ax.imshow(grid, origin="lower", aspect="auto",
                               extent=(xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy), cmap="viridis")
                fig.colorbar(im, ax=ax, label=label)
                if free and planner == "optimized":
                    ax.plot(free[0]["mount_x"], free[0]["mount_y"], "r*", ms=14, label="free-mount optimum")
                    ax.legend(fontsize=7, loc="upper left")
                ax.set_xlabel("mount offset x [m]")
                ax.set_ylabel("mount offset y [m]")
                ax.set_title(label, fontsize=9)
            fig.suptitle(f"{Path(study.problem_path).stem}: mount-offset study ({planner})")
            name = f"heatmaps_{planner}.png"
        save_figure(fig, directory / name, dpi=110)
        names.append(name)
    return names


def _invariance_lines(table: StudyTable, limits_q1) -> list[str]:
    pairs = mirrored_pairs(table, limits_q1)
    if not pairs:
        return []
    lines = ["### Invariance check: mirrored mounts", "",
             "Turning the platform by 180° maps the mount (x, y) onto (−x, −y) with the arm base on the same world "
             f"path, so the two must give the same joint peak (within {100 * INVARIANCE_TOLERANCE:g} %) wherever the "
             "better plan, turned round, keeps the base joint inside its ±155° stops; where it does not (its q1 "
             "shifted by 180° leaves them) the verdict is *q1 stop*: the stops are not symmetric about a turned "
             "platform, and the mirror image is not a feasible plan.", "",
             f"*q1 stop* also requires the worse point to hold its base joint at a stop (within {Q1_STOP_MARGIN_DEG:g}°: "
             "the stop limits it) or, when it does not, to be no worse than a solve from the better plan turned round "
             "(IPOPT repairs it at the stop): the last column says what that start gave (*kept*: it was lower, and is "
             "the point's value).", "",
             "| mount x, y [m] | joint peak | mirror (−x, −y) | difference | verdict | turned-round start gave |",
             "|---|---|---|---|---|---|"]
    for p in pairs:
        attempt = "kept" if p["from_mirror"] else "" if p["mirror_attempt_peak"] is None else \
            f"{100 * p['mirror_attempt_peak']:.2f} %"
        lines.append(f"| {p['mount'][0]:.3f}, {p['mount'][1]:.3f} | {100 * p['peak']:.2f} % | {100 * p['mirror_peak']:.2f} % | "
                     f"{100 * p['difference']:.2f} % | {p['verdict']} | {attempt} |")
    bad = sum(p["verdict"] == "DISAGREE" for p in pairs)
    return lines + ["", f"{len(pairs)} pairs, {bad} disagreeing without a joint stop to explain it.", ""]


def _readme(study: Study, table: StudyTable, figures: list[str], facts: dict | None = None) -> str:
    name = Path(study.problem_path).stem
    lines = [f"# {name}: {'mount-offset' if study.kind == 'mount' else 'joint/wheel weight'} study", "",
             "Produced by `omniwmr-opt study` (see `results/README.md`); do not edit by hand. "
             f"{len(study.points)} grid points (plus the free-mount optimum where the optimizer ran); every point "
             "in `points.csv`.", ""]
    for planner in study.planners:
        rows = table.select(planner, success_only=True)
        failed = len(table.select(planner)) - len(rows)
        lines += [f"## {planner}", "", f"{len(rows)} points solved, {failed} failed or infeasible.", ""]
        if not rows:
            continue
        if study.kind == "mount":
            lines += ["| criterion | best mount offset x, y [m] | value |", "|---|---|---|"]
            for crit, (_, text) in CRITERIA.items():
                try:
                    r = table.best(crit, planner)
                except ValueError:
                    continue
                lines.append(f"| {text} | {r['mount_x']:.3f}, {r['mount_y']:.3f} | {r[crit]:.4g} |")
            free = [r for r in rows if r.get("label") == "free"]
            if free:
                f = free[0]
                lines += ["", f"Free-mount optimum (the optimizer choosing the offset too): x = {f['mount_x']:.3f} m, "
                          f"y = {f['mount_y']:.3f} m; largest joint peak {100 * f['peak_joint_norm']:.2f} %, "
                          f"wheel {100 * f['peak_wheel_norm']:.2f} % of limit."]
            if planner == "optimized" and study.kind == "mount" and study.starts != "single":
                changed = sum(1 for r in rows if r.get("propagated"))
                store = study.out / "points" / "optimized"
                tried = [t for p in study.points for t in tried_seeds(store, p.index)]
                solved = sum(1 for t in tried if len(t) > 2 and t[2] > 0)
                lines += ["", f"Basin propagation: {changed} point(s) changed (re-solved from a neighbour's solution, or "
                          f"the mirror's turned round, and kept because the objective fell); {len(tried)} such starts "
                          f"judged, {solved} of them worth a solve"
                          + (f", in {facts['rounds']} round(s) this run; "
                             + ("no neighbour improves any point now." if facts["settled"] else "NOT settled.")
                             if facts else ".")]
            if planner == "optimized":
                lines += [""] + _invariance_lines(table, load_job(study.problem_path).limits.joint_position[0])
            grid = [r for r in rows if r.get("label") == "grid"]
            if len(grid) >= 2:
                j = np.array([r["peak_joint_norm"] for r in grid])
                w = np.array([r["peak_wheel_norm"] for r in grid])
                sj, sw = 100 * (j.max() / j.min() - 1), 100 * (w.max() / w.min() - 1)
                verdict = "confirms" if sw > sj else "refutes"
                lines += ["", f"Across the grid the largest joint peak spans {100 * j.min():.2f}–{100 * j.max():.2f} % "
                          f"of its limit (relative spread {sj:.1f} %) and the largest wheel peak "
                          f"{100 * w.min():.2f}–{100 * w.max():.2f} % (relative spread {sw:.1f} %). The seed paper "
                          f"found the mounting position to matter more for the wheels than for the joints; with the "
                          f"{planner} planner this study {verdict} it."]
        else:
            lines += ["| w_J | w_W | joint peak [% of limit] | wheel peak [% of limit] | mount x, y [m] |",
                      "|---|---|---|---|---|"]
            for r in rows:
                lines.append(f"| {r['w_joints']:.2f} | {r['w_wheels']:.2f} | {100 * r['peak_joint_norm']:.2f} | "
                             f"{100 * r['peak_wheel_norm']:.2f} | {r['mount_x']:.3f}, {r['mount_y']:.3f} |")
        lines.append("")
    lines += ["## Figures", ""] + [f"![{f}](plots/{f})" for f in figures] + [""]
    return "\n".join(lines)


def _refine(study: Study, planner: str, run, progress: bool) -> dict | None:
    """A mount study's basin propagation, after its optimized points (unless ``starts`` is single)."""
    if planner == "optimized" and study.starts != "single":
        return propagate(study, run, progress)
    return None


def _extra_rows(study: Study, rows, run) -> list[dict]:
    """A mount study's free-mount optimum, where the optimizer ran."""
    return _free_optimum(study, rows, run) if "optimized" in study.planners else []


def _write(study: Study, table: StudyTable, facts: dict) -> None:
    """A mount or Pareto study's plots and ``README.md``."""
    with atomic_directory(study.out / "plots") as tmp:
        figures = _plots(study, table, tmp)
    (study.out / "README.md").write_text(_readme(study, table, figures, facts))


register_kind(StudyKind("mount", mount_study, solve_chain, _write, refine=_refine, extra_rows=_extra_rows))
register_kind(StudyKind("pareto", pareto_study, solve_chain, _write))

__all__ = ["CRITERIA", "Study", "StudyTable", "basin_family", "mirrored_pairs", "mount_study", "pareto_study",
           "parse_range", "run_study", "solve_chain"]
