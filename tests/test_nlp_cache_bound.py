"""The built-NLP cache's bound: least recently used entries evicted after a store, the size setting, and
`cache info` showing the bound."""

import os
import time
from pathlib import Path

import pytest

from omniwmr_opt.cli import main
from omniwmr_opt.errors import ConfigError
from omniwmr_opt.planners import nlp_cache
from omniwmr_opt.planners.nlp import build_nlp
from omniwmr_opt.studies.speed import DEFAULT_SPEEDS, speed_factors, study_problem

PROBLEM = Path(__file__).resolve().parent / "data" / "gravity_posture.yaml"
NODES = 4  # small NLPs (~3 MB, ~0.4 s to build): the bound's behaviour, not the optimizer's, is under test


def on_disk(root: Path) -> int:
    """Bytes of every file under the cache folder, hidden folders included."""
    return sum(f.stat().st_size for f in root.rglob("*") if f.is_file())


def folders(root: Path) -> set[str]:
    return {d.name for d in root.iterdir()}


def test_cache_stays_within_its_bound_over_a_speed_study(tmp_path, monkeypatch):
    """The 13 structures of a default speed study (13 time grids: the study's own point problems) built with
    room for three entries: after every build the folder holds at most the bound and exactly the three most
    recently used entries; a hit on the oldest entry refreshes it, so the next store evicts the next oldest."""
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    a, b, n = (float(v) for v in DEFAULT_SPEEDS.split(":"))
    factors = speed_factors(a, b, int(n))
    assert len(factors) == 13
    problems = [study_problem(str(PROBLEM), float(s), NODES) for s in factors]

    assert build_nlp(problems[0]).cache == "miss"
    (first,) = folders(tmp_path)
    entry = on_disk(tmp_path)
    bound = int(3.5 * entry)  # the entries differ by a few hundred bytes: room for three, not four
    monkeypatch.setenv(nlp_cache.SIZE_ENV, str(bound))
    lru = [first]  # the model: keys, least recently used first (the last three are the ones kept)
    index = {first: 0}  # key -> its problem
    refreshed = []
    for i, problem in enumerate(problems[1:], start=1):
        if i >= 3 and i % 3 == 0:  # a hit on the oldest entry: the one the next store would evict
            oldest = lru[-3]
            before = folders(tmp_path)
            assert build_nlp(problems[index[oldest]]).cache == "hit"
            assert folders(tmp_path) == before  # a hit stores nothing and evicts nothing
            lru.remove(oldest)
            lru.append(oldest)
            refreshed.append(oldest)
        before = folders(tmp_path)
        assert build_nlp(problem).cache == "miss"
        (new,) = folders(tmp_path) - before
        lru.append(new)
        index[new] = i
        assert on_disk(tmp_path) <= bound, f"after structure {i + 1}: {on_disk(tmp_path)} B > bound {bound} B"
        assert folders(tmp_path) == set(lru[-3:]), f"after structure {i + 1}: not the three most recently used"
        if refreshed and i % 3 == 0:
            assert refreshed[-1] in folders(tmp_path)  # survived the store that followed its hit
    assert len(refreshed) == 4
    _, count, size = nlp_cache.usage()
    assert count == 3 and size <= bound
    # the entries kept load (hit) and are whole
    assert build_nlp(problems[-1]).cache == "hit"


def make_entry(root: Path, name: str, size: int, used: float) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / nlp_cache.FILE).write_bytes(b"x" * size)
    os.utime(folder, (used, used))
    return folder


def test_eviction_keeps_the_new_entry_and_other_processes_work(tmp_path, monkeypatch):
    """Oldest first down to the bound, never the entry just stored (even if it is the oldest); a hidden
    half-written folder of another process is left alone while young and removed once stale; an entry that
    another process deletes in the meantime is no error."""
    now = time.time()
    for k, name in enumerate("abcde"):
        make_entry(tmp_path, name, 1000, now - 100 + k)  # a oldest ... e newest
    young_tmp = make_entry(tmp_path, ".f-tmp123", 1000, now - 60)
    stale_tmp = make_entry(tmp_path, ".g-tmp456", 1000, now - 2 * nlp_cache.STALE_TMP_S)
    os.utime(stale_tmp / nlp_cache.FILE, (now - 2 * nlp_cache.STALE_TMP_S,) * 2)

    freed = nlp_cache.evict(tmp_path, keep="a", bound=3000)
    assert folders(tmp_path) == {"a", "d", "e", young_tmp.name}
    assert freed == 2000

    # another process deletes "d" between the listing and the eviction
    listed = nlp_cache.entries

    def racing(root):
        found = listed(root)
        (root / "d" / nlp_cache.FILE).unlink()
        (root / "d").rmdir()
        return found

    monkeypatch.setattr(nlp_cache, "entries", racing)
    nlp_cache.evict(tmp_path, keep="e", bound=1000)
    assert folders(tmp_path) == {"e", young_tmp.name}


@pytest.mark.parametrize("text, expected", [("500M", 500_000_000), ("2G", 2_000_000_000), ("123456", 123_456),
                                            ("1.5g", 1_500_000_000), ("800k", 800_000), ("2GB", 2_000_000_000),
                                            ("1GiB", 2**30), (" 64 M ", 64_000_000), ("0", 0)])
def test_size_parser(text, expected):
    assert nlp_cache.parse_size(text) == expected


@pytest.mark.parametrize("text", ["", "M", "-5M", "5X", "1e9", "lots", "5iB"])
def test_size_parser_refuses_what_is_not_a_size(text):
    with pytest.raises(ValueError):
        nlp_cache.parse_size(text)


def test_bound_setting(tmp_path, monkeypatch):
    """Default 1 GB, the variable's value, 0 for none; a bad value: a one-line error naming the variable,
    raised before anything is built."""
    monkeypatch.delenv(nlp_cache.SIZE_ENV, raising=False)
    assert nlp_cache.cache_bound() == 1_000_000_000
    monkeypatch.setenv(nlp_cache.SIZE_ENV, "250M")
    assert nlp_cache.cache_bound() == 250_000_000
    monkeypatch.setenv(nlp_cache.SIZE_ENV, "0")
    assert nlp_cache.cache_bound() is None
    monkeypatch.setenv(nlp_cache.SIZE_ENV, "2 gigs")
    with pytest.raises(ConfigError) as err:
        nlp_cache.cache_bound()
    message = str(err.value)
    assert nlp_cache.SIZE_ENV in message and "2 gigs" in message and "\n" not in message

    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))

    def build():
        raise AssertionError("built although the bound is malformed")

    with pytest.raises(ConfigError):
        nlp_cache.functions("k" * 32, build)


def test_cache_info_shows_the_bound(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path))
    make_entry(tmp_path, "a" * 32, 1_500_000, time.time())
    make_entry(tmp_path, "b" * 32, 1_000_000, time.time())
    monkeypatch.setenv(nlp_cache.SIZE_ENV, "500M")
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert f"{tmp_path}: 2 problem structure(s), 2.5 MB of 500.0 MB" in out and nlp_cache.SIZE_ENV in out
    monkeypatch.delenv(nlp_cache.SIZE_ENV)
    assert main(["cache"]) == 0
    assert "2.5 MB of 1.0 GB" in capsys.readouterr().out
    monkeypatch.setenv(nlp_cache.SIZE_ENV, "0")
    assert main(["cache"]) == 0
    assert "2.5 MB (no bound)" in capsys.readouterr().out
    monkeypatch.setenv(nlp_cache.SIZE_ENV, "big")
    assert main(["cache"]) == 2
    err = capsys.readouterr().err
    assert nlp_cache.SIZE_ENV in err and len(err.strip().splitlines()) == 1
