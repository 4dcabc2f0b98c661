"""A long multi-start compiles its quick library first (planners/compile_first.py): the schedule the rule
simulates, the library's numbers (the VM's, to the bit, so the plan does not depend on which starts ran
compiled), and its place beside the optimized library (planners/compiled.py)."""

import re
import warnings

import casadi as ca
import numpy as np
import pytest

from omniwmr_opt.planners import compile_first, compiled, multistart
from omniwmr_opt.planners.nlp import build_nlp
from omniwmr_opt.problem import load_problem, problem_from_dict
from omniwmr_opt.solve import plan_problem

from .conftest import PROBLEMS, needs_compiler, problem_data

pytestmark = pytest.mark.usefixtures("no_compile_queue_left")


def test_the_schedule_is_each_start_taken_by_the_first_free_process():
    """Six starts on two processes, 10 s each on the VM and 6 s on the library, ready at 5 s. By hand: the
    second process solves one on the VM (0-10); the first, free at 5, takes the next on the library (5-11),
    then 10-16, 11-17, 16-22, 17-23. All on the VM: three rounds of 10 s."""
    assert compile_first.makespan(6, 2, 10.0, 6.0) == 30.0
    assert compile_first.makespan(6, 2, 10.0, 6.0, ready_s=5.0) == 23.0
    assert compile_first.compile_pays(6, 2, 10.0, 6.0, 5.0)
    # case 2's shape: four starts of 1.65 s, a 2.5 s compile: the first round is over before it is ready
    # (0-1.65-3.3 on the second process, 2.5-3.7 on the first, then 3.3-4.5) against 3.3 s on the VM
    assert compile_first.makespan(4, 2, 1.65, 1.2, ready_s=2.5) == pytest.approx(4.5)
    assert not compile_first.compile_pays(4, 2, 1.65, 1.2, 2.5)
    # one process: the compile pays once the starts' savings exceed it
    assert compile_first.makespan(4, 1, 2.0, 1.5, ready_s=1.0) == 7.0
    assert compile_first.compile_pays(4, 1, 2.0, 1.5, 1.9) and not compile_first.compile_pays(4, 1, 2.0, 1.5, 2.1)


def test_two_rounds_or_fewer_are_not_even_timed(monkeypatch, tmp_path):
    """No more starts than twice the processes: nothing timed, nothing compiled (with a structure that
    could be compiled, and a rule that would say yes)."""
    monkeypatch.setattr(compile_first, "evaluation_time", lambda nlp: pytest.fail("timed"))
    monkeypatch.setattr(compiled, "compile_target", lambda key: (tmp_path, "cc"))
    monkeypatch.setattr(compile_first, "compile_pays", lambda *args: True)
    monkeypatch.setattr(compiled, "compile_entry", lambda *args, **kwargs: pytest.fail("compiled"))

    class Stub:
        functions = {k: ca.Function("f", [], []) for k in ("nlp", "grad_f", "jac_g", "hess_lag", "objective_terms")}
        cache_key = "stub"

    assert compile_first.compile_first(Stub(), 4, 2) is None
    assert compile_first.compile_first(Stub(), 2, 1) is None
    with pytest.raises(BaseException, match="timed"):  # one start more: timed
        compile_first.compile_first(Stub(), 5, 2)


@needs_compiler
def test_a_multistart_compiled_first_gives_the_vms_plan(tmp_path, monkeypatch):
    """Case 1a on a coarse grid, six starts, the rule made to compile. In one process every start then
    solves on the quick library; on two, this process compiles while the worker solves on the VM (which
    starts end up on which is a race). Either way the plan and every start's status, iterations and
    objective are the all-VM multi-start's to the last bit, and the background queue still holds the
    structure (its optimized library after the command)."""
    problem = problem_from_dict(problem_data("case1_straight_440", {"solver.nodes": 20}))
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "vm"))
    on_vm = plan_problem(problem, "optimized", progress=False, workers=2)["optimized"]
    monkeypatch.setenv(compiled.MODE_ENV, "background")
    monkeypatch.setattr(compile_first, "compile_pays", lambda *args: True)
    for workers in (1, 2):
        monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / f"compiled{workers}"))
        first = plan_problem(problem, "optimized", progress=False, workers=workers)["optimized"]
        (entry,) = (tmp_path / f"compiled{workers}").glob(f"*/{compiled.QUICK_LIB}")
        assert entry.parent in compiled.queued()
        rows = [r for r in first.summary["starts"] if r.get("objective") is not None]
        assert len(rows) > 4
        if workers == 1:
            assert all(r["derivatives"] == "compiled -O0" for r in rows)
        for a, b in zip(on_vm.summary["starts"], first.summary["starts"]):
            assert (a["start"], a.get("status"), a.get("iterations"), a.get("objective"), a.get("chosen")) == \
                   (b["start"], b.get("status"), b.get("iterations"), b.get("objective"), b.get("chosen"))
        for field in ("q", "qd", "qdd", "tau_arm", "tau_wheel"):
            np.testing.assert_array_equal(getattr(on_vm.plan, field), getattr(first.plan, field))


@needs_compiler
def test_a_worker_adopts_the_library_compiled_for_the_starts(tmp_path, monkeypatch):
    """A multi-start worker's NLP, built before the library existed (on the VM), solves its next start on
    the library once the command's process has compiled it."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "background")
    problem = load_problem(PROBLEMS / "case2_zigzag_offset.yaml")
    source = multistart.problem_source(problem, 8)
    try:
        worker = multistart.worker_nlp(source)
        assert compiled.backend_of(worker.functions) == "vm"
        folder, cc = compiled.compile_target(worker.cache_key)
        assert compiled.compile_entry(folder, cc, worker.functions, quick=True)
        assert compiled.compile_target(worker.cache_key) is None  # compiled: nothing left to compile now
        from omniwmr_opt.planners.starts import candidate_starts

        start = next(st for st in candidate_starts(problem, None) if st.feasible)
        row, fields = multistart._solve_start_remotely((source, start, None, None, None))
        assert row["derivatives"] == "compiled -O0" and fields["success"]
    finally:
        multistart.worker_nlp.cache_clear()


@needs_compiler
def test_the_quick_library_serves_until_the_optimized_one_replaces_it(tmp_path, monkeypatch):
    """Quick, then optimized: a build loads the quick library while it is the only one (a multi-start
    worker's too), and a background build still queues the optimized compile; a ``wait`` build compiles
    the optimized one (from the entry's VM functions) rather than take the quick one; once it is in place
    the quick library is gone, the optimized one is loaded, and an NLP on the quick one adopts it. Both give
    the VM's numbers to the bit."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "background")
    problem = load_problem(PROBLEMS / "case2_zigzag_offset.yaml")
    vm = build_nlp(problem, n_intervals=8)
    folder = tmp_path / vm.cache_key
    assert compiled.compile_entry(folder, compiled.c_compiler(), vm.functions, quick=True)
    assert (folder / compiled.QUICK_LIB).is_file() and not (folder / compiled.LIB).exists()
    compiled._queue.clear()
    quick = build_nlp(problem, n_intervals=8)
    assert compiled.backend_of(quick.functions) == "compiled" and folder in compiled.queued()
    loaded = build_nlp(problem, n_intervals=8, compile_mode=compiled.LOAD_ONLY)
    assert compiled.describe(loaded.functions) == "compiled -O0"
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "compiling failed" on the way
        optimized = build_nlp(problem, n_intervals=8)
    assert compiled.describe(optimized.functions) == "compiled"
    assert (folder / compiled.LIB).is_file() and not (folder / compiled.QUICK_LIB).exists()
    assert loaded.adopt_library() and compiled.describe(loaded.functions) == "compiled"
    rng = np.random.default_rng(5)
    x, p = rng.normal(size=vm.n_x), np.r_[1.0, 0.5, rng.normal(size=len(vm.parameters()) - 2)]
    lam = rng.normal(size=len(vm.lbg))
    for name in ("jac_g", "hess_lag"):
        args = (x, p, 1.3, lam)[:vm.functions[name].n_in()]
        want = [np.asarray(ca.densify(r)) for r in vm.functions[name].call(list(args))]
        for nlp in (quick, optimized):
            got = [np.asarray(ca.densify(r)) for r in nlp.functions[name].call(list(args))]
            for a, b in zip(want, got):
                np.testing.assert_array_equal(a, b)


@needs_compiler
@pytest.mark.parametrize("writer", ["literal", "binary"])
def test_constant_arrays_rewritten_compile_to_the_same_numbers(tmp_path, writer):
    """A function whose generated C holds a long index list (with CasADi's -1 for a structural zero) and a
    long constant vector: written as string literals, or as binary files the assembler includes (compiled
    in their folder), the arrays compile to the VM's outputs to the bit; a short array, and a long one
    holding infinities (not plain numbers), stay as CasADi wrote them."""
    if writer == "binary" and not compiled.ELF:
        pytest.skip("binary arrays are written for ELF assemblers only")
    rng = np.random.default_rng(11)
    n = 1000
    x = ca.MX.sym("x", n)
    weights = ca.DM(rng.normal(size=n) * 10.0 ** rng.integers(-12, 12, size=n))
    picked = x[rng.permutation(n).tolist()]
    sparse = ca.MX(ca.Sparsity.lower(40), x[:820])
    edges = ca.DM(rng.normal(size=300))
    edges[7], edges[11] = np.inf, -np.inf  # written as casadi_inf: an array the rewrite leaves as it was
    f = ca.Function("f", [x], [weights * picked + 3.0, ca.densify(sparse) @ x[:40], x[:5] * ca.DM([1, 2, 3, 4, 5]),
                               ca.fmin(x[:300], edges)])
    cg = ca.CodeGenerator("f.c", {"with_header": False})
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    source = (tmp_path / "f.c").read_text()
    rewritten = compiled.literal_arrays(source) if writer == "literal" else compiled.binary_arrays(source, tmp_path)
    assert rewritten.count("_data)\n") >= 2 and "casadi_real casadi_c" in rewritten  # the 5-vector stays
    # the array with infinities kept as CasADi wrote it
    assert re.search(r"static const casadi_real casadi_c\d+\[300\] = \s*\{[^}]*casadi_inf", rewritten)
    if writer == "binary":
        assert len(list(tmp_path.glob("*.bin"))) >= 2 and ".incbin" in rewritten
    (tmp_path / "f.c").write_text(rewritten)
    import subprocess

    subprocess.run([compiled.c_compiler(), *compiled.QUICK_FLAGS, str(tmp_path / "f.c"), "-o", str(tmp_path / "f.so")],
                   check=True, cwd=tmp_path)
    lib = ca.external("f", str(tmp_path / "f.so"))
    arg = rng.normal(size=n)
    for want, got in zip(f(arg), lib(arg)):
        np.testing.assert_array_equal(np.asarray(want), np.asarray(got))
