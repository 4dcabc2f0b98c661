"""The NLP's functions compiled to C (planners/compiled.py): the same numbers and the same plan as CasADi's
VM, stored beside the cache entry, and the VM when no compiler can be found."""

import casadi as ca
import numpy as np
import pytest

from omniwmr_opt.planners import baseline_plan, compiled
from omniwmr_opt.planners.nlp import build_nlp
from omniwmr_opt.planners.nlp_cache import FUNCTIONS
from omniwmr_opt.planners.solving import initial_guess, solve_nlp
from omniwmr_opt.problem import load_problem

from .conftest import PROBLEMS, needs_compiler

N = 12  # intervals: a small NLP of case 2 (compiles in seconds; IPOPT converges on it)
pytestmark = pytest.mark.usefixtures("no_compile_queue_left")


@pytest.fixture(scope="module")
def case2():
    return load_problem(PROBLEMS / "case2_zigzag_offset.yaml")


@pytest.fixture(scope="module")
def both(case2, tmp_path_factory):
    """The NLP built on the VM (cache off) and compiled (``wait``: compiled before the build returns)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("OMNIWMR_OPT_CACHE", str(tmp_path_factory.mktemp("compiled_cache")))
        mp.setenv(compiled.MODE_ENV, "wait")
        fast = build_nlp(case2, n_intervals=N)
    return build_nlp(case2, n_intervals=N, cache=False), fast


def outputs(f, args):
    """Every output of ``f`` at ``args``, dense, with its sparsity's nonzero pattern."""
    res = f.call(list(args))
    return [(np.asarray(ca.densify(r)), f.sparsity_out(i)) for i, r in enumerate(res)]


@needs_compiler
def test_compiled_functions_equal_the_vms(both, rng):
    """nlp, grad_f, jac_g, hess_lag: the same outputs, sparsities included, to 1e-12 relative, at random
    x, p and multipliers (a library function bound to the wrong name, a wrong input order or a dropped
    output would show)."""
    vm, fast = both
    assert compiled.backend_of(vm.functions) == "vm"
    assert compiled.backend_of(fast.functions) == "compiled"
    for _ in range(3):
        x = rng.normal(size=vm.n_x)
        p = np.r_[rng.uniform(0.2, 2.0, 2), rng.normal(size=len(vm.parameters()) - 2)]
        lam_f, lam_g = rng.uniform(0.1, 2.0), rng.normal(size=len(vm.lbg))
        for name in FUNCTIONS:
            args = (x, p, lam_f, lam_g)[:vm.functions[name].n_in()]
            want, got = outputs(vm.functions[name], args), outputs(fast.functions[name], args)
            assert len(want) == len(got)
            for (a, sa), (b, sb) in zip(want, got):
                assert sa == sb, name
                assert np.abs(a).max() > 0, name
                np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.abs(a).max(), err_msg=name)


@needs_compiler
def test_compiled_solve_gives_the_vms_plan(both, case2):
    """From the same start, IPOPT on the compiled functions takes the VM's path: the same iterations and
    the same solution to 1e-9."""
    vm, fast = both
    base = baseline_plan(case2)
    a = solve_nlp(vm, initial_guess(vm, base), progress=False)
    b = solve_nlp(fast, initial_guess(fast, base), progress=False)
    assert a.success and b.success
    assert a.iterations == b.iterations
    np.testing.assert_allclose(b.x, a.x, rtol=1e-9, atol=1e-9 * np.abs(a.x).max())
    assert b.objective == pytest.approx(a.objective, rel=1e-9)
    np.testing.assert_allclose(b.plan.tau_arm, a.plan.tau_arm, rtol=1e-9, atol=1e-9 * np.abs(a.plan.tau_arm).max())


@needs_compiler
def test_library_stored_beside_the_entry_and_loaded_from_it(case2, tmp_path, monkeypatch):
    """One library per structure, in the entry's folder; a second build loads it without compiling;
    ``off`` keeps the VM even when a library exists; a damaged library is compiled again."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    first = build_nlp(case2, n_intervals=8)
    (entry,) = [d for d in tmp_path.iterdir() if not d.name.startswith(".")]
    lib = entry / compiled.LIB
    assert first.cache == "miss" and compiled.backend_of(first.functions) == "compiled" and lib.is_file()
    assert sorted(p.name for p in entry.iterdir()) == sorted([compiled.LIB, "functions.casadi"])  # no leftovers
    stamp = lib.stat().st_mtime_ns
    again = build_nlp(case2, n_intervals=8)
    assert again.cache == "hit" and compiled.backend_of(again.functions) == "compiled"
    assert lib.stat().st_mtime_ns == stamp  # loaded, not compiled again
    monkeypatch.setenv(compiled.MODE_ENV, "off")
    assert compiled.backend_of(build_nlp(case2, n_intervals=8).functions) == "vm"
    monkeypatch.delenv(compiled.MODE_ENV)  # the caller's own "off" keeps the VM as well
    assert compiled.backend_of(build_nlp(case2, n_intervals=8, compile_mode="off").functions) == "vm"
    monkeypatch.setenv(compiled.MODE_ENV, "off")
    # another structure, its entry stored without a library, then a damaged one put there (a new file:
    # a library a process has loaded is never written over, only replaced)
    build_nlp(case2, n_intervals=10)
    (other,) = [d for d in tmp_path.iterdir() if not d.name.startswith(".") and d != entry]
    (other / compiled.LIB).write_bytes(b"not a shared library")
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    repaired = build_nlp(case2, n_intervals=10)
    assert compiled.backend_of(repaired.functions) == "compiled" and (other / compiled.LIB).stat().st_size > 1000


def test_without_a_compiler_the_vm_solves(case2, tmp_path, monkeypatch):
    """No compiler to be found (an empty PATH, CC unset; then CC naming a missing one): the build neither
    compiles nor fails, reports "vm", stores no library, and the solve succeeds."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    monkeypatch.setenv("PATH", str(tmp_path / "no-bin"))
    monkeypatch.delenv("CC", raising=False)
    assert compiled.c_compiler() is None
    nlp = build_nlp(case2, n_intervals=N)
    assert compiled.backend_of(nlp.functions) == "vm"
    sol = solve_nlp(nlp, initial_guess(nlp, baseline_plan(case2)), progress=False)
    assert sol.success
    monkeypatch.setenv("CC", "no-such-cc")
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    assert compiled.c_compiler() is None
    assert compiled.backend_of(build_nlp(case2, n_intervals=N).functions) == "vm"
    assert not list(tmp_path.glob(f"*/{compiled.LIB}"))


@needs_compiler
def test_a_failing_compiler_falls_back_to_the_vm(case2, tmp_path, monkeypatch):
    """A compiler that exits with an error: a warning, the VM, no library and no lock left behind."""
    fake = tmp_path / "bin" / "cc"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho broken >&2\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    monkeypatch.setenv("CC", str(fake))
    with pytest.warns(RuntimeWarning, match="broken"):
        nlp = build_nlp(case2, n_intervals=8)
    assert compiled.backend_of(nlp.functions) == "vm"
    assert not list((tmp_path / "cache").glob(f"*/{compiled.LIB}"))
    assert not list((tmp_path / "cache").glob(f"*/{compiled.LOCK}"))


@needs_compiler
def test_an_assembler_without_incbin_gets_the_literal_arrays(case2, tmp_path, monkeypatch, rng):
    """A compiler whose assembler refuses the arrays as binary files (a wrapper that fails on `.incbin`):
    the library is compiled again with the arrays as string literals, and gives the VM's numbers."""
    if not compiled.ELF:
        pytest.skip("binary arrays are written for ELF assemblers only")
    fake = tmp_path / "bin" / "cc"
    fake.parent.mkdir()
    fake.write_text(f"#!/bin/sh\nfor a; do case \"$a\" in *.c) grep -q incbin \"$a\" && exit 1;; esac; done\n"
                    f"exec {compiled.c_compiler()} \"$@\"\n")
    fake.chmod(0o755)
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    monkeypatch.setenv("CC", str(fake))
    nlp = build_nlp(case2, n_intervals=8)
    assert compiled.backend_of(nlp.functions) == "compiled"
    monkeypatch.setenv(compiled.MODE_ENV, "off")
    vm = build_nlp(case2, n_intervals=8)
    x = rng.normal(size=nlp.n_x)
    p = np.zeros(nlp.functions["jac_g"].size1_in(1))
    for want, got in zip(vm.functions["jac_g"].call([x, p]), nlp.functions["jac_g"].call([x, p])):
        assert want.sparsity() == got.sparsity()
        assert np.array_equal(np.array(want.nonzeros()), np.array(got.nonzeros()), equal_nan=True)


@needs_compiler
def test_a_compiled_structure_loads_without_its_vm_functions(case2, tmp_path, monkeypatch, rng):
    """Once a structure has its library, a build loads the library alone (the entry's VM functions, tens
    of MB for a job, are not read: the cache is never asked for them) and its functions are the
    structure's own: the same constraint values as a build on the VM."""
    from omniwmr_opt.planners import nlp_cache

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "wait")
    build_nlp(case2, n_intervals=8)

    def unread(*args, **kwargs):
        raise AssertionError("the VM functions were read")

    monkeypatch.setattr(nlp_cache, "functions", unread)
    again = build_nlp(case2, n_intervals=8)
    assert again.cache == "hit" and compiled.backend_of(again.functions) == "compiled"
    vm = build_nlp(case2, n_intervals=8, cache=False)
    x = rng.normal(size=vm.n_x)
    keepout = (-1.0, 0.0, -0.325)
    np.testing.assert_allclose(again.constraints(x, keepout), vm.constraints(x, keepout), rtol=1e-12, atol=1e-12)


@needs_compiler
def test_a_vm_nlp_adopts_the_library_another_process_compiled(case2, tmp_path, monkeypatch):
    """A study's worker that found its structure not yet compiled solves on the VM; once the library is in
    the entry (compiled by another process), ``adopt_library`` switches to it, and the next solve from the
    same start takes the VM's path: the same iterations and plan to 1e-9. Without a library it stays on the
    VM. The caller's compile mode is the default; ``$OMNIWMR_OPT_COMPILE`` overrides it."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "off")
    worker = build_nlp(case2, n_intervals=N, compile_mode="wait")  # the environment's "off" wins
    assert compiled.backend_of(worker.functions) == "vm" and worker.cache_key is not None
    monkeypatch.delenv(compiled.MODE_ENV)
    assert not worker.adopt_library() and compiled.backend_of(worker.functions) == "vm"
    base = baseline_plan(case2)
    on_vm = solve_nlp(worker, initial_guess(worker, base), progress=False)
    vm_solver = worker.solver()[0]
    other = build_nlp(case2, n_intervals=N, compile_mode="wait")  # another process: compiles, then loads
    assert compiled.backend_of(other.functions) == "compiled"
    assert worker.adopt_library() and compiled.backend_of(worker.functions) == "compiled"
    assert worker.solver()[0] is not vm_solver  # IPOPT built anew on the library's functions
    adopted = solve_nlp(worker, initial_guess(worker, base), progress=False)
    assert on_vm.success and adopted.success and adopted.iterations == on_vm.iterations
    np.testing.assert_allclose(adopted.x, on_vm.x, rtol=1e-9, atol=1e-9 * np.abs(on_vm.x).max())
    assert adopted.objective == pytest.approx(on_vm.objective, rel=1e-9)
    assert not build_nlp(case2, n_intervals=N, cache=False).adopt_library()  # no entry: nothing to adopt


def test_the_background_compile_is_at_the_lowest_priority_before_its_first_import(tmp_path):
    """The detached compile's first lines (``compiled.BOOTSTRAP``) lower its priority before it imports
    this package: a stand-in package on its path records, when it is imported, the process's nice and
    (on Linux) its scheduling group's, and the module gets FOLDER and CC as its arguments. Lowered only
    after the imports, the compile took a core at full priority for 1-2 s beside the first round of
    starts."""
    import os
    import subprocess
    import sys

    fake = tmp_path / "omniwmr_opt"
    (fake / "planners").mkdir(parents=True)
    (fake / "__init__.py").write_text(
        "import os, pathlib\n"
        "group = pathlib.Path('/proc/self/autogroup')\n"
        "seen = f'{os.nice(0)} ' + (group.read_text().split()[-1] if group.exists() else '19')\n"
        f"pathlib.Path({str(tmp_path / 'seen')!r}).write_text(seen)\n")
    (fake / "planners" / "__init__.py").write_text("")
    (fake / "planners" / "compiled.py").write_text(
        f"import pathlib, sys\npathlib.Path({str(tmp_path / 'argv')!r}).write_text(repr(sys.argv[1:]))\n")
    subprocess.run([sys.executable, "-c", compiled.BOOTSTRAP, "/some folder", "gcc -O1"], check=True, timeout=60,
                   env={**os.environ, "PYTHONPATH": str(tmp_path)}, cwd=tmp_path, start_new_session=True)
    nice, group_nice = (int(v) for v in (tmp_path / "seen").read_text().split())
    assert nice == 19 and group_nice == 19
    assert (tmp_path / "argv").read_text() == repr(["/some folder", "gcc -O1"])  # what __main__ reads


@needs_compiler
def test_a_background_compile_waits_for_the_command_then_compiles_every_queued_entry(case2, tmp_path, monkeypatch):
    """``background`` in the command's process: a build returns the VM's functions and queues its entry (no
    process started, no lock); :func:`compiled.start_queued` takes every queued entry's lock before it
    returns and starts one detached process for all of them, which leaves both libraries and no lock; the
    next build loads the library. In a worker process the compile starts at once. A child stopped by
    SIGTERM mid-queue leaves no lock behind."""
    import multiprocessing
    import signal
    import subprocess
    import time

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "background")
    started, real_popen = [], subprocess.Popen

    def popen(args, **kwargs):
        started.append(real_popen(args, **kwargs))
        return started[-1]

    monkeypatch.setattr(compiled.subprocess, "Popen", popen)
    assert compiled.queued() == []
    for n in (8, 9):
        assert compiled.backend_of(build_nlp(case2, n_intervals=n).functions) == "vm"
    entries = compiled.queued()
    assert len(entries) == 2 and not started
    assert not any((e / compiled.LOCK).exists() or (e / compiled.LIB).exists() for e in entries)
    compiled.start_queued()
    assert compiled.queued() == [] and len(started) == 1
    assert [str(e) for e in entries] == started[0].args[-2:]
    assert all((e / compiled.LOCK).exists() for e in entries)  # before the child has even started
    started[0].wait(timeout=300)
    assert all((e / compiled.LIB).is_file() and not (e / compiled.LOCK).exists() for e in entries)
    assert compiled.backend_of(build_nlp(case2, n_intervals=8).functions) == "compiled"
    compiled.start_queued()
    assert len(started) == 1  # nothing queued, nothing started

    for n in (10, 11):
        build_nlp(case2, n_intervals=n)
    entries = compiled.queued()
    compiled.start_queued()
    child = started[-1]
    deadline = time.monotonic() + 120
    while (entries[0] / compiled.LOCK).read_text() != str(child.pid) and time.monotonic() < deadline:
        time.sleep(0.05)  # until the child holds the first entry's lock: its signal handler is set
    child.send_signal(signal.SIGTERM)
    child.wait(timeout=60)
    assert not any((e / compiled.LOCK).exists() for e in entries)

    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())  # as in a worker process
    build_nlp(case2, n_intervals=12)
    assert compiled.queued() == [] and len(started) == 3
    started[-1].wait(timeout=300)


def test_a_multistart_worker_loads_a_library_but_never_compiles(case2, tmp_path, monkeypatch):
    """``LOAD_ONLY`` (a multi-start worker's builds): no library, the VM's functions and nothing queued or
    started; with the library there, the library. ``$OMNIWMR_OPT_COMPILE`` still overrides it."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.delenv(compiled.MODE_ENV, raising=False)
    monkeypatch.setattr(compiled, "start_background", lambda *a, **k: pytest.fail("a compile was started"))
    nlp = build_nlp(case2, n_intervals=8, compile_mode=compiled.LOAD_ONLY)
    assert compiled.backend_of(nlp.functions) == "vm" and compiled.queued() == []
    if compiled.c_compiler() is not None:
        assert compiled.compile_entry(tmp_path / nlp.cache_key, compiled.c_compiler())
        again = build_nlp(case2, n_intervals=8, compile_mode=compiled.LOAD_ONLY)
        assert compiled.backend_of(again.functions) == "compiled"
    for value, want in (("off", "off"), ("background", compiled.LOAD_ONLY), ("wait", compiled.LOAD_ONLY),
                        ("", compiled.LOAD_ONLY)):
        monkeypatch.setenv(compiled.MODE_ENV, value)
        assert compiled.mode(compiled.LOAD_ONLY) == want


def test_a_stale_lock_that_cannot_be_removed_is_not_taken(tmp_path, monkeypatch):
    """A lock older than ``STALE_LOCK_S`` is taken over, unless it cannot be removed (a read-only cache):
    then the entry is left alone, without retrying forever."""
    import os
    import time
    from pathlib import Path

    lock = tmp_path / compiled.LOCK
    lock.write_text("12345")
    old = time.time() - compiled.STALE_LOCK_S - 10
    os.utime(lock, (old, old))

    def refuse(self, missing_ok=False):
        raise PermissionError(self)

    with monkeypatch.context() as m:
        m.setattr(Path, "unlink", refuse)
        assert compiled.take_lock(tmp_path) is False
    assert compiled.take_lock(tmp_path) is True and lock.read_text() == str(os.getpid())
