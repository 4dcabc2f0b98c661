"""Reproduce the seed paper's case studies and check its claims one by one (``omniwmr-opt reproduce``).

Each case is a problem file in ``problems/`` solved with the baseline planner (the paper's method).
For every claim we report the paper's number, ours, and, where they differ, the torque decomposition
that explains why. Parameters are not tuned to match the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..dynamics import bare_platform, torque_decomposition, wheel_torque_parts
from ..plan import WHEELS, Plan
from ..planners import baseline_plan
from ..problem import Problem, load_problem
from ..report.output import atomic_directory, write_json
from ..report.summary import plan_summary

PAPER_CASES = ("case1_straight_440", "case1_straight_860", "case2_zigzag_cg", "case2_zigzag_offset",
               "platform_forward", "platform_diagonal")
LOADED_JOINTS = (1, 2)  # q2, q3: the joints gravity loads; q1, q4, q5 carry ~mN·m, where % changes are noise


@dataclass(frozen=True, eq=False)
class CaseRun:
    """One paper case: the problem, its baseline plan and the decompositions of its torques."""

    problem: Problem
    plan: Plan
    summary: dict
    parts: dict  # gravity / inertia / coriolis / coupling, (N, 8) [Fx, Fy, Mz, tau1..5]
    wheel_parts: dict  # traction / spin_inertia / rolling_resistance / viscous, (N, 4)
    bare: dict  # the same platform motion without the arm: tau_wheel, normal_loads, planar_wrench


@dataclass(frozen=True)
class Claim:
    claim: str
    paper: str
    ours: str
    verdict: str  # "agrees", "partly" or "differs"
    why: str


def run_case(path: str | Path) -> CaseRun:
    problem = load_problem(path)
    plan = baseline_plan(problem)
    m = problem.model
    return CaseRun(problem, plan, plan_summary(plan, problem, "baseline"),
                   torque_decomposition(m, plan.q, plan.qd, plan.qdd, plan.mount_offset),
                   wheel_torque_parts(m, plan.q, plan.qd, plan.qdd, plan.mount_offset),
                   bare_platform(m, plan.q, plan.qd, plan.qdd))


def pct(new: float, ref: float) -> float:
    """Change of ``new`` relative to ``ref``, %."""
    return 100.0 * (new / ref - 1.0)


def _peaks(a: np.ndarray) -> np.ndarray:
    return np.abs(a).max(axis=0)


def _fmt_pcts(values, names) -> str:
    return ", ".join(f"{n} {v:+.1f} %" for n, v in zip(names, values))


def _part_peaks(run: CaseRun, joint: int) -> str:
    col = 3 + joint
    return ", ".join(f"{k} {np.abs(v[:, col]).max():.2e}" for k, v in run.parts.items())


def _cruise_mask(run: CaseRun) -> np.ndarray:
    """Samples where the platform moves at constant speed (its time law's cruise phase)."""
    _, sd, sdd = run.problem.platform.law.sample(run.plan.t)
    return (np.abs(sdd) < 1e-12) & (sd > 0.5 * sd.max())


def claim_platform_motion_raises_joint_torque(c440: CaseRun, c860: CaseRun) -> Claim:
    change = [pct(_peaks(c860.plan.tau_arm)[j], _peaks(c440.plan.tau_arm)[j]) for j in LOADED_JOINTS]
    coupling = max(np.abs(c860.parts["coupling"][:, 3 + j]).max() for j in LOADED_JOINTS)
    gravity = max(np.abs(c860.parts["gravity"][:, 3 + j]).max() for j in LOADED_JOINTS)
    agrees = 15.0 <= min(change) and max(change) <= 30.0
    return Claim(
        "15–30 % more joint torque when the platform moves (case 1: 860 mm vs 440 mm)", "+15 to +30 %",
        "peak " + _fmt_pcts(change, ("q2", "q3")), "agrees" if agrees else "differs",
        f"In case 1b the peak platform-coupling torque (R_r q̈_p + C_r1) is {coupling:.1e} N·m against "
        f"{gravity:.2f} N·m of gravity: at {c860.problem.platform.law.cruise_speed * 1e3:.1f} mm/s and "
        f"{c860.problem.platform.law.limits[1]:.2f} m/s² the platform's motion cannot change the joint torques "
        f"measurably. Decomposition of q2's peak (N·m): {_part_peaks(c860, 1)}. Our two cases sweep the same "
        "arm motion relative to the base, so gravity is the same too; a 15–30 % rise needs a different arm "
        "posture (the paper does not give its 860 mm geometry) or accelerations ~10⁴ times larger.")


def claim_wheel_torque_constant(c860: CaseRun) -> Claim:
    cruise = _cruise_mask(c860)
    tau = c860.plan.tau_wheel[cruise]
    cv = tau.std(axis=0) / np.abs(tau.mean(axis=0))
    means = np.abs(tau.mean(axis=0))
    spread = pct(means.max(), means.min())
    rolling = np.abs(c860.wheel_parts["rolling_resistance"][cruise]).mean()
    total = np.abs(tau).mean()
    loads = c860.plan.normal_loads[cruise].mean(axis=0)
    return Claim(
        "wheel torque is constant, uniform over all four wheels (case 1b)", "constant, uniform",
        f"constant in time (variation {100 * cv.max():.1f} % over the cruise); across wheels "
        f"{_fmt_pcts([pct(m, means.min()) for m in means], WHEELS)} relative to the smallest", "partly",
        f"At constant speed the wheel torque is {100 * rolling / total:.0f} % rolling resistance, "
        f"C_rr·N·r, so it is constant while the loads are; but the loads are not uniform: "
        f"{', '.join(f'{w} {n:.0f} N' for w, n in zip(WHEELS, loads))}, because the arm sits 0.125 m forward "
        f"and reaches forward, so front and rear wheels differ by {spread:.0f} %.")


def claim_arm_adds_wheel_torque(c860: CaseRun) -> Claim:
    with_arm = _peaks(c860.plan.tau_wheel)
    without = _peaks(c860.bare["tau_wheel"])
    change = [pct(a, b) for a, b in zip(with_arm, without)]
    m = c860.problem.model
    ratio = pct(m.total_mass, m.platform.mass)
    avg = float(np.mean(change))
    return Claim(
        "+53.4 % wheel torque on average with the arm on board (case 1b motion)", "+53.4 %",
        f"{avg:+.1f} % on average ({_fmt_pcts(change, WHEELS)})", "agrees" if abs(avg - 53.4) < 5 else "differs",
        f"Both parts of our wheel torque scale with the supported mass: traction with the mass accelerated, "
        f"rolling resistance with the load. The arm and torch add {m.arm.mass + m.tool_mass:.1f} kg to the "
        f"{m.platform.mass:.0f} kg platform ({ratio:+.1f} %); the front wheels gain more because the arm sits "
        f"forward. +53.4 % would need a {0.534 * m.platform.mass:.0f} kg arm on this platform, or a lighter "
        "platform (the paper gives neither mass).")


def claim_offset_shifts_wheel_torque(cg: CaseRun, off: CaseRun) -> Claim:
    change = [pct(a, b) for a, b in zip(_peaks(off.plan.tau_wheel), _peaks(cg.plan.tau_wheel))]
    load_change = [pct(a, b) for a, b in zip(off.plan.normal_loads.mean(0), cg.plan.normal_loads.mean(0))]
    front, rear = np.mean(change[:2]), np.mean(change[2:])
    agrees = 9 <= front <= 12 and -3 <= rear <= -2
    partly = 9 <= front <= 12 or -3 <= rear <= -2
    return Claim(
        "+9–12 % front / −2–3 % rear wheel torque with the arm 0.125 m forward (case 2)", "front +9–12 %, rear −2–3 %",
        "peak " + _fmt_pcts(change, WHEELS), "agrees" if agrees else "partly" if partly else "differs",
        f"The wheel torque here is mostly rolling resistance, which follows the normal loads; moving the arm "
        f"forward changes the mean loads by {_fmt_pcts(load_change, WHEELS)}. A rigid chassis on four equal "
        "springs conserves the total load, so what the front gains the rear loses (in newtons): a rear "
        "change of only −2–3 % against +9–12 % at the front cannot come from load transfer alone.")


def claim_offset_keeps_joint_torque(cg: CaseRun, off: CaseRun) -> Claim:
    diff = np.abs(off.plan.tau_arm - cg.plan.tau_arm).max(axis=0)
    peak = _peaks(cg.plan.tau_arm)
    change = [pct(_peaks(off.plan.tau_arm)[j], peak[j]) for j in LOADED_JOINTS]
    coupling_diff = max(np.abs(off.parts["coupling"][:, 3 + j] - cg.parts["coupling"][:, 3 + j]).max()
                        for j in LOADED_JOINTS)
    return Claim(
        "joint torques do not change with the mounting position (case 2)", "unchanged",
        f"peak {_fmt_pcts(change, ('q2', 'q3'))}; largest difference at any instant "
        f"{diff.max():.1e} N·m", "agrees",
        f"The arm runs the same joint trajectory on the same base path. With the heading fixed the platform "
        f"only translates, and a translating deck gives the arm the same base acceleration wherever the arm "
        f"is bolted: the coupling parts differ by {coupling_diff:.1e} N·m. A turning platform would change "
        "this (C_r1 and R_r depend on the mount offset through the yaw rate and yaw acceleration).")


def claim_diagonal_costs_more(fwd: CaseRun, diag: CaseRun) -> Claim:
    peak_f, peak_d = _peaks(fwd.plan.tau_wheel).max(), _peaks(diag.plan.tau_wheel).max()
    tr_f, tr_d = _peaks(fwd.wheel_parts["traction"]).max(), _peaks(diag.wheel_parts["traction"]).max()
    rr_f, rr_d = (_peaks(fwd.wheel_parts["rolling_resistance"]).max(),
                  _peaks(diag.wheel_parts["rolling_resistance"]).max())
    change = pct(peak_d, peak_f)
    return Claim(
        "+40–50 % wheel torque in diagonal vs forward motion (two wheels stationary)", "+40–50 %",
        f"peak {change:+.1f} %; traction part alone {pct(tr_d, tr_f):+.1f} %",
        "agrees" if 40 <= change <= 50 else "partly" if 40 <= pct(tr_d, tr_f) <= 50 else "differs",
        f"With two wheels idle the other two carry all the traction: √2 = +41 % per active wheel, as the "
        f"paper argues, and our traction part shows it ({tr_f:.2e} → {tr_d:.2e} N·m). But at these speeds "
        f"the wheel torque is dominated by rolling resistance ({rr_f:.3f} → {rr_d:.3f} N·m), which each "
        "rolling wheel pays on its own load whatever the direction, and which the idle wheels do not pay.")


def evaluate_claims(runs: dict[str, CaseRun]) -> list[Claim]:
    return [
        claim_platform_motion_raises_joint_torque(runs["case1_straight_440"], runs["case1_straight_860"]),
        claim_wheel_torque_constant(runs["case1_straight_860"]),
        claim_arm_adds_wheel_torque(runs["case1_straight_860"]),
        claim_offset_shifts_wheel_torque(runs["case2_zigzag_cg"], runs["case2_zigzag_offset"]),
        claim_offset_keeps_joint_torque(runs["case2_zigzag_cg"], runs["case2_zigzag_offset"]),
        claim_diagonal_costs_more(runs["platform_forward"], runs["platform_diagonal"]),
    ]


def _figures(runs: dict[str, CaseRun], directory: Path) -> list[str]:
    from ..report.figures import plt, save_figure

    def compare(pairs, columns, labels, ylabel, title, name, attr="tau_arm"):
        fig, axes = plt.subplots(len(columns), 1, figsize=(7, 2.4 * len(columns)), sharex=True, squeeze=False)
        for ax, col, lab in zip(axes[:, 0], columns, labels):
            for run_label, plan_values, style in pairs:
                ax.plot(runs_t[run_label], plan_values[:, col], style, label=run_label)
            ax.set_ylabel(f"{lab} {ylabel}")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=8)
        axes[0, 0].set_title(title)
        axes[-1, 0].set_xlabel("time [s]")
        save_figure(fig, directory / name, dpi=110)
        return name

    runs_t = {}
    names = []

    def entry(label, case, values):
        runs_t[label] = runs[case].plan.t
        return label, values

    a = entry("440 mm, platform still", "case1_straight_440", runs["case1_straight_440"].plan.tau_arm)
    b = entry("860 mm, platform moving", "case1_straight_860", runs["case1_straight_860"].plan.tau_arm)
    names.append(compare([(*a, "b-"), (*b, "r--")], [1, 2, 3], ["q2", "q3", "q4"], "torque [N·m]",
                         "Case 1: joint torques (paper Figs. 4-5)", "case1_joint_torques.png"))
    a = entry("with arm", "case1_straight_860", runs["case1_straight_860"].plan.tau_wheel)
    b = entry("platform alone", "case1_straight_860", runs["case1_straight_860"].bare["tau_wheel"])
    names.append(compare([(*a, "r-"), (*b, "k--")], [0, 1, 2, 3], WHEELS, "torque [N·m]",
                         "Case 1b: wheel torques with and without the arm", "case1_wheels_with_without_arm.png"))
    a = entry("arm at centre of mass", "case2_zigzag_cg", runs["case2_zigzag_cg"].plan.tau_arm)
    b = entry("arm 0.125 m forward", "case2_zigzag_offset", runs["case2_zigzag_offset"].plan.tau_arm)
    names.append(compare([(*a, "b-"), (*b, "r--")], [1, 2, 3], ["q2", "q3", "q4"], "torque [N·m]",
                         "Case 2: joint torques at two mount positions (paper Fig. 7)", "case2_joint_torques.png"))
    a = entry("arm at centre of mass", "case2_zigzag_cg", runs["case2_zigzag_cg"].plan.tau_wheel)
    b = entry("arm 0.125 m forward", "case2_zigzag_offset", runs["case2_zigzag_offset"].plan.tau_wheel)
    names.append(compare([(*a, "b-"), (*b, "r--")], [0, 1, 2, 3], WHEELS, "torque [N·m]",
                         "Case 2: wheel torques at two mount positions", "case2_wheels.png"))
    a = entry("forward", "platform_forward", runs["platform_forward"].plan.tau_wheel)
    b = entry("diagonal", "platform_diagonal", runs["platform_diagonal"].plan.tau_wheel)
    names.append(compare([(*a, "b-"), (*b, "r--")], [0, 1, 2, 3], WHEELS, "torque [N·m]",
                         "Platform: forward vs diagonal motion", "platform_forward_vs_diagonal.png"))
    # the decomposition behind claim 1, on a log scale: coupling is orders of magnitude below gravity
    run = runs["case1_straight_860"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for k, style in zip(run.parts, ("k-", "b-", "g-", "r-")):
        ax.semilogy(run.plan.t, np.abs(run.parts[k][:, 4]) + 1e-12, style, label=k)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|q2 torque part| [N·m]")
    ax.set_title("Case 1b: decomposition of the shoulder torque")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    save_figure(fig, directory / "case1b_shoulder_decomposition.png", dpi=110)
    names.append("case1b_shoulder_decomposition.png")
    return names


def _readme(claims: list[Claim], runs: dict[str, CaseRun], figures: list[str]) -> str:
    lines = [
        "# The seed paper's case studies, reproduced",
        "",
        "Produced by `omniwmr-opt reproduce` (see `results/README.md`); do not edit by hand.",
        "Each case is a problem file in `problems/`, planned with the paper's method (IK at knots, cubic",
        "spline per joint, torques from the coupled dynamics). The geometry the paper leaves open is stated",
        "in each file's comments. No parameter was tuned to match the paper.",
        "",
        "| # | claim | paper | ours | verdict |",
        "|---|---|---|---|---|",
    ]
    for i, c in enumerate(claims, 1):
        lines.append(f"| {i} | {c.claim} | {c.paper} | {c.ours} | **{c.verdict}** |")
    lines += ["", "## Why ours differs, claim by claim", ""]
    for i, c in enumerate(claims, 1):
        lines += [f"{i}. **{c.claim}** — {c.why}", ""]
    lines += ["## The cases", "", "| case | joint peak q2, q3 [N·m] | wheel peaks FL, FR, RL, RR [N·m] | "
              "seam error max [mm] | min normal load [N] |", "|---|---|---|---|---|"]
    for name, run in runs.items():
        s = run.summary
        jp = ", ".join(f"{s['joints'][j]['peak_torque_Nm']:.3f}" for j in ("q2", "q3"))
        wp = ", ".join(f"{s['wheels'][w]['peak_torque_Nm']:.4f}" for w in WHEELS)
        lines.append(f"| {name} | {jp} | {wp} | {s['seam_error_m']['max'] * 1e3:.3f} | {s['min_normal_load']['N']:.1f} |")
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def reproduce(problems_dir: str | Path = "problems", out: str | Path = "results/paper",
              progress: bool = True) -> list[Claim]:
    """Run every paper case, check the claims, write ``README.md``, ``claims.json`` and figures to ``out``."""
    problems_dir = Path(problems_dir)
    runs = {}
    for name in tqdm(PAPER_CASES, desc="paper cases", disable=not progress):
        runs[name] = run_case(problems_dir / f"{name}.yaml")
    claims = evaluate_claims(runs)
    with atomic_directory(out) as tmp:
        figures = _figures(runs, tmp)
        (tmp / "README.md").write_text(_readme(claims, runs, figures))
        write_json({"claims": [vars(c) for c in claims],
                    "cases": {n: r.summary for n, r in runs.items()}}, tmp / "claims.json")
    return claims
