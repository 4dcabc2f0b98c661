"""The compile of an NLP's derivative library with its constant arrays as string literals or as binary files
the assembler includes (``planners/compiled.py``: ``literal_arrays``, ``binary_arrays``), measured in one run.

    python benchmarks/compile_arrays.py [--repeat 2] [--no-record]

For case 2 at N = 100 and the 10 m seam (N = 300): CasADi's C generation once (``codegen``,
``compiled.generated_source``), then per writer and round the rewrite of the arrays (``rewrite``) and the
compile (``gcc``) at the quick library's flags (``-O0``) and the optimized one's (``-O1``). Each library is
loaded and its Jacobian and Hessian are evaluated at one point beside the VM's: ``same`` says they agree to
the bit; ``evaluation`` is one evaluation of both, the fastest of ten per round (the writers must not
change it). Times are the fastest of ``--repeat`` rounds, the two writers interleaved (the machine is
shared). Ratios literal / binary.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from record import write_record
from revision import ROOT

sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from omniwmr_opt.dynamics.batch import compile_library  # noqa: E402
from omniwmr_opt.planners import compiled  # noqa: E402
from omniwmr_opt.planners.compile_first import evaluation_time, middle_of_bounds  # noqa: E402
from omniwmr_opt.planners.nlp import build_nlp  # noqa: E402
from omniwmr_opt.problem import load_problem  # noqa: E402

CASES = {"case2-100": (ROOT / "problems" / "case2_zigzag_offset.yaml", 100),
         "long": (ROOT / "benchmarks" / "problems" / "long_straight_10m.yaml", None)}
WRITERS = {"literal": lambda source, folder: compiled.literal_arrays(source), "binary": compiled.binary_arrays}
FLAGS = {"-O0": compiled.QUICK_FLAGS, "-O1": compiled.FLAGS}


def evaluation_s(functions: dict, library: Path, nlp, rounds: int = 10) -> float:
    """s of one evaluation of the library's Jacobian and Hessian, the fastest of ``rounds``."""
    loaded = compiled.load(library, functions)
    return min(evaluation_time(nlp, loaded) for _ in range(rounds))


def same_numbers(functions: dict, library: Path, nlp) -> bool:
    """The library's Jacobian and Hessian at the middle of the bounds equal the VM's to the bit (a NaN where the
    VM has one: some rows divide by a variable that is 0 there)."""
    loaded = compiled.load(library, functions)
    x = middle_of_bounds(nlp)
    p = np.zeros(functions["jac_g"].size1_in(1))
    lam = np.linspace(-1.0, 1.0, functions["hess_lag"].size1_in(3))
    for name, args in (("jac_g", (x, p)), ("hess_lag", (x, p, 1.0, lam))):
        for want, got in zip(functions[name].call(list(args)), loaded[name].call(list(args))):
            if want.sparsity() != got.sparsity() or not np.array_equal(np.array(want.nonzeros()), np.array(got.nonzeros()),
                                                                       equal_nan=True):
                return False
    return True


def measure(case: str, repeat: int) -> list[dict]:
    path, nodes = CASES[case]
    nlp = build_nlp(load_problem(path), nodes, compile_mode="off")
    functions = nlp.functions
    rows = {}
    with tempfile.TemporaryDirectory(prefix="omniwmr-compile-") as tmp:
        folder = Path(tmp)
        start = time.perf_counter()
        source = compiled.generated_source(functions, folder)
        codegen = time.perf_counter() - start
        for _ in range(repeat):
            for writer, rewrite in WRITERS.items():
                for flag, flags in FLAGS.items():
                    work = folder / f"{writer}{flag}"
                    work.mkdir(exist_ok=True)
                    start = time.perf_counter()
                    text = rewrite(source, work)
                    rewritten = time.perf_counter() - start
                    (work / "derivatives.c").write_text(text)
                    start = time.perf_counter()
                    compile_library(compiled.c_compiler(), flags, work / "derivatives.c", work / "lib.so",
                                    compiled.COMPILE_TIMEOUT_S).check_returncode()
                    gcc = time.perf_counter() - start
                    row = rows.setdefault((writer, flag), {"case": case, "writer": writer, "flags": flag,
                                                           "codegen_s": codegen, "rewrite_s": rewritten, "gcc_s": gcc,
                                                           "source_MB": len(text) / 1e6})
                    row["rewrite_s"], row["gcc_s"] = min(row["rewrite_s"], rewritten), min(row["gcc_s"], gcc)
                    row["evaluation_ms"] = min(row.get("evaluation_ms", np.inf),
                                               1e3 * evaluation_s(functions, work / "lib.so", nlp))
                    if "same" not in row:
                        row["same"] = same_numbers(functions, work / "lib.so", nlp)
    for row in rows.values():
        row["total_s"] = row["codegen_s"] + row["rewrite_s"] + row["gcc_s"]
        print(f"{case:10} {row['writer']:8} {row['flags']}  codegen {row['codegen_s']:5.2f} s  "
              f"rewrite {row['rewrite_s']:5.2f} s  gcc {row['gcc_s']:5.2f} s  source {row['source_MB']:5.1f} MB  "
              f"evaluation {row['evaluation_ms']:6.2f} ms  same numbers {row['same']}", flush=True)
    return list(rows.values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    if compiled.c_compiler() is None:
        sys.exit("no C compiler on this machine")
    if not compiled.ELF:
        sys.exit("binary arrays are written for ELF assemblers only (Linux)")
    rows = [row for case in CASES for row in measure(case, args.repeat)]
    summary = []
    for case in CASES:
        for flag in FLAGS:
            lit, binary = (next(r for r in rows if r["case"] == case and r["writer"] == w and r["flags"] == flag)
                           for w in ("literal", "binary"))
            summary.append(f"{case} {flag}: literal / binary, rewrite + gcc {(lit['rewrite_s'] + lit['gcc_s']):.2f} / "
                           f"{(binary['rewrite_s'] + binary['gcc_s']):.2f} s = "
                           f"{(lit['rewrite_s'] + lit['gcc_s']) / (binary['rewrite_s'] + binary['gcc_s']):.2f}x; "
                           f"with the code generation ({lit['codegen_s']:.2f} s) {lit['total_s'] / binary['total_s']:.2f}x; "
                           f"same numbers: {lit['same'] and binary['same']}")
    for line in summary:
        print(line)
    if not args.no_record:
        write_record("compile-arrays", [{"title": "the library's compile per writer", "rows": rows}], summary)


if __name__ == "__main__":
    main()
