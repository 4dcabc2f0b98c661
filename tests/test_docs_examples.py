"""The documentation as tests: every Python block of README.md and docs/ runs, the problem-file
reference lists every key of the schema, the outputs page every plan-table column, and the README stays
a front door (short, nothing dated, no revision hashes) whose test command is the one CI runs."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.M | re.S)


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def python_blocks():
    for page in PAGES:
        for k, match in enumerate(BLOCK.finditer(page.read_text())):
            yield pytest.param(match.group(1), id=f"{page.relative_to(ROOT)}#{k}")


@pytest.mark.parametrize("code", list(python_blocks()))
def test_python_block_runs(code, monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)  # the examples name files relative to the repository root
    monkeypatch.setenv("OMNIWMR_OPT_CACHE", str(tmp_path / "cache"))
    exec(compile(code, "<docs>", "exec"), {"__name__": "__docs__"})


def test_there_are_examples():
    assert len(list(python_blocks())) >= 5


def schema_keys(schema: dict) -> set[tuple[str, str]]:
    """(object, key) for every property of the top level and of every ``$defs`` entry, nested inline
    objects included."""
    found = set()

    def walk(owner: str, node):
        if isinstance(node, dict):
            for key, spec in node.get("properties", {}).items():
                found.add((owner, key))
                walk(owner, spec)
            for key in ("items", "additionalProperties"):
                walk(owner, node.get(key))
            for key in ("anyOf", "oneOf", "allOf", "prefixItems"):
                for sub in node.get(key, []):
                    walk(owner, sub)
        elif isinstance(node, list):
            for sub in node:
                walk(owner, sub)

    walk("(top level)", {k: v for k, v in schema.items() if k != "$defs"})
    for name, node in schema.get("$defs", {}).items():
        walk(name, node)
    return found


def test_problem_file_reference_lists_every_schema_key():
    hooks = _hooks()
    schema = json.loads((ROOT / "problems" / "problem.schema.json").read_text())
    page = hooks.render_markers((ROOT / "docs" / "problem-files.md").read_text())
    sections = {chunk.split("\n", 1)[0]: chunk for chunk in page.split("\n### ")[1:]}
    keys = schema_keys(schema)
    assert len(keys) > 80
    missing = [(owner, key) for owner, key in sorted(keys)
               if owner not in sections or not re.search(rf"^\| `{re.escape(key)}`", sections[owner], re.M)]
    assert not missing


def test_outputs_page_lists_every_committed_plan_column():
    page = (ROOT / "docs" / "outputs.md").read_text()
    listed = set(re.findall(r"`([A-Za-z_0-9]+)`", page))
    ranges = re.findall(r"`([A-Za-z_]*?)(\d)` … `\1(\d)`", page)
    for prefix, lo, hi in ranges:
        listed |= {f"{prefix}{i}" for i in range(int(lo), int(hi) + 1)}
    columns = set()
    for plan in (ROOT / "results").glob("*/*/plan.csv"):
        columns |= set(plan.open().readline().strip().split(","))
    # an arm's joints, documented as `q1` … `qn`: every index of such a prefix (a UR5's q6, a Panda's q7)
    open_ranges = set(re.findall(r"`([A-Za-z_]+?)1` … `\1n`", page)) | set(re.findall(r"… `([A-Za-z_]+?)n`", page))
    listed |= {c for c in columns if any(re.fullmatch(rf"{p}\d+", c) for p in open_ranges)}
    assert columns and not sorted(columns - listed)


def test_generated_parts_render():
    hooks = _hooks()
    for name, render in hooks.RENDERERS.items():
        assert render().strip(), name


def test_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text)
    assert not re.search(r"\b[0-9a-f]{7}\b", text)
    assert not re.search(r"\b(before|after)\b", text, re.I)
    assert "10.1007/978-981-10-8597-0_16" in text and "MIT" in text


def test_ci_runs_the_readme_test_command_then_builds_the_docs():
    readme, ci = (ROOT / "README.md").read_text(), (ROOT / ".ci" / "run").read_text()
    command = "python3.11 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/python -m pytest -q"
    assert command in readme
    lines = [line.strip() for line in ci.splitlines()]
    assert command in lines
    build = next(i for i, line in enumerate(lines) if "mkdocs build --strict" in line)
    assert build > lines.index(command)
