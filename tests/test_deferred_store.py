"""The command's NLP cache entries written after its solves (nlp_cache.stores_deferred): the same entry as an
immediate store, the functions meanwhile from memory, another process's entry left alone, and the
background compile of a deferred entry still queued."""

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from omniwmr_opt.planners import compiled, nlp_cache
from omniwmr_opt.planners.nlp import build_nlp
from omniwmr_opt.problem import load_problem

PROBLEM = Path(__file__).resolve().parent / "data" / "gravity_posture.yaml"
NODES = 4


def _stored(path: Path) -> dict:
    return dict(zip(nlp_cache.FUNCTIONS, ca.FileDeserializer(str(path)).unpack()))


def _outputs(functions: dict) -> list[np.ndarray]:
    """Every stored function evaluated at the same inputs (each input a fixed ramp of its size)."""
    out = []
    for name in nlp_cache.FUNCTIONS:
        f = functions[name]
        args = [np.linspace(-0.3, 0.7, f.numel_in(i)).reshape(f.size_in(i), order="F") for i in range(f.n_in())]
        out += [np.asarray(v.full()) for v in f.call([ca.DM(a) for a in args])]
    return out


def test_a_deferred_entry_is_written_on_leaving_and_is_the_immediate_one(tmp_path, monkeypatch):
    problem = load_problem(PROBLEM)
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "deferred"))
    with nlp_cache.stores_deferred():
        nlp = build_nlp(problem, NODES)
        assert nlp.cache == "miss" and nlp_cache.pending(nlp.cache_key)
        assert not (tmp_path / "deferred").exists() or not any((tmp_path / "deferred").iterdir())
        again = build_nlp(problem, NODES)  # the same structure again, in this process: from memory
        assert again.cache == "hit" and again.functions["nlp"] is nlp.functions["nlp"]
    entry = tmp_path / "deferred" / nlp.cache_key / nlp_cache.FILE
    assert entry.is_file() and not nlp_cache.pending(nlp.cache_key)

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "immediate"))
    direct = build_nlp(problem, NODES)
    assert direct.cache == "miss" and direct.cache_key == nlp.cache_key
    immediate = tmp_path / "immediate" / nlp.cache_key / nlp_cache.FILE
    for a, b in zip(_outputs(_stored(entry)), _outputs(_stored(immediate)), strict=True):
        np.testing.assert_array_equal(a, b)
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "deferred"))
    assert build_nlp(problem, NODES).cache == "hit"  # the next command loads it


def test_an_entry_another_process_stored_meanwhile_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    with nlp_cache.stores_deferred():
        nlp = build_nlp(load_problem(PROBLEM), NODES)
        folder = tmp_path / nlp.cache_key
        folder.mkdir(parents=True)
        (folder / nlp_cache.FILE).write_bytes(b"another process's entry")
        packed = []
        monkeypatch.setattr(nlp_cache.ca, "FileSerializer", lambda path: packed.append(path))
        nlp_cache.store_deferred(nlp.cache_key)
        assert packed == []  # not even serialized: that is the time the deferral saves
        assert not nlp_cache.pending(nlp.cache_key)
    assert (folder / nlp_cache.FILE).read_bytes() == b"another process's entry"


def test_a_deferred_entry_is_still_queued_for_its_background_compile(tmp_path, monkeypatch):
    """In ``background`` mode the build queues the compile of an entry not written yet; after the deferred
    store the queue hands it to the compile (here: the folder holds the entry when it is taken)."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    monkeypatch.setenv(compiled.MODE_ENV, "background")
    monkeypatch.setattr(compiled, "c_compiler", lambda: "cc-that-is-never-run")
    handed = []
    monkeypatch.setattr(compiled, "start_background", lambda folders, cc, locked=False: handed.extend(folders))
    monkeypatch.setattr(compiled, "_queue", {})
    with nlp_cache.stores_deferred():
        nlp = build_nlp(load_problem(PROBLEM), NODES)
        folder = tmp_path / nlp.cache_key
        assert compiled.queued() == [folder] and not folder.exists()
    compiled.start_queued()
    assert handed == [folder] and (folder / nlp_cache.FILE).is_file()
    (folder / compiled.LOCK).unlink()


def test_an_entry_that_was_never_stored_is_not_handed_to_the_compile(tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "_queue", {tmp_path / "never-stored": "cc"})
    handed = []
    monkeypatch.setattr(compiled, "start_background", lambda folders, cc, locked=False: handed.extend(folders))
    compiled.start_queued()
    assert handed == []


def test_an_entry_is_written_when_the_command_fails_after_building_it(tmp_path, monkeypatch):
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    with pytest.raises(RuntimeError, match="after the build"), nlp_cache.stores_deferred():
        nlp = build_nlp(load_problem(PROBLEM), NODES)
        raise RuntimeError("after the build")
    assert (tmp_path / nlp.cache_key / nlp_cache.FILE).is_file() and not nlp_cache.pending(nlp.cache_key)
