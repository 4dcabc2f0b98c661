"""MkDocs hooks: the pages' generated parts, rendered at build time from the files they describe.

A page asks for a generated part with a marker on a line of its own, ``<!-- generated: NAME -->``:

- ``schema-reference``: every key of ``problems/problem.schema.json`` (type, default, description);
- ``benchmarks``: every machine-written run in ``benchmarks/results/*.json``;
- ``paper-claims``: the claims table of ``results/paper/claims.json``;
- ``job-results``: the weld jobs' cycle and peaks from ``results/<job>/<planner>/summary.json``;
- ``speed-answers``: the answer sentence of every ``results/<problem>/study_speed/README.md``;
- ``decisions``: the list of ``docs/decisions/*.md`` with their dates.

Images under ``results/`` named in :data:`RESULT_IMAGES` are added to the site as ``assets/results/...``.
Everything here uses the standard library only, so the tests can import it without MkDocs.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = ROOT / "problems" / "problem.schema.json"
BENCHMARK_RESULTS = ROOT / "benchmarks" / "results"
RESULTS = ROOT / "results"
DECISIONS = ROOT / "docs" / "decisions"
MARKER = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.M)
RESULT_IMAGES = (
    "case2_zigzag_offset/animation.gif",
    "case2_zigzag_offset/study_mount/plots/heatmaps_optimized.png",
    "case2_zigzag_offset/study_speed/plots/speed.png",
    "bracket_four_fillets/timeline.png",
)
JOBS = ("bracket_four_fillets", "stiffener_both_sides")


# --- problem files -------------------------------------------------------------------------------

def _ref_name(ref: str) -> str:
    return ref.rsplit("/", 1)[-1]


def _type(spec: dict) -> str:
    """A short type description of a schema node, naming the sections it refers to."""
    if "$ref" in spec:
        name = _ref_name(spec["$ref"])
        return f"[{name}](#{name.lower()})"
    if "const" in spec:
        return f"`{json.dumps(spec['const'])}`"
    if "enum" in spec:
        return " | ".join(f"`{json.dumps(v)}`" for v in spec["enum"])
    for key in ("anyOf", "oneOf"):
        if key in spec:
            return " or ".join(_type(s) for s in spec[key])
    kind = spec.get("type", "any")
    if kind == "array":
        items = spec.get("items")
        inner = _type(items) if isinstance(items, dict) else "any"
        if "prefixItems" in spec:
            inner = ", ".join(_type(s) for s in spec["prefixItems"])
            return f"[{inner}]"
        return f"list of {inner}"
    if kind == "object" and isinstance(spec.get("additionalProperties"), dict):
        return f"map of {_type(spec['additionalProperties'])}"
    bounds = [f"{op} {spec[k]}" for k, op in (("minimum", "≥"), ("exclusiveMinimum", ">"), ("maximum", "≤"),
                                               ("exclusiveMaximum", "<")) if k in spec]
    return kind + (f" ({', '.join(bounds)})" if bounds else "")


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _default(spec: dict) -> str:
    if "default" not in spec:
        return ""
    value = spec["default"]
    if isinstance(value, dict | list) and len(json.dumps(value)) > 40:
        return "see section"
    return f"`{json.dumps(value, ensure_ascii=False)}`"


def _refs(spec) -> list[str]:
    """Names of the ``$defs`` a node refers to, in order."""
    found = []
    if isinstance(spec, dict):
        if "$ref" in spec:
            found.append(_ref_name(spec["$ref"]))
        for key, value in spec.items():
            if key != "discriminator":
                found += _refs(value)
    elif isinstance(spec, list):
        for value in spec:
            found += _refs(value)
    return found


def schema_sections(schema: dict) -> list[tuple[str, dict, list[str]]]:
    """The schema's objects in the order a reader meets them from the top level: (name, node, paths),
    ``paths`` being the dotted keys at which the object appears (``seams[].timing``)."""
    defs = schema.get("$defs", {})
    order, paths = ["(top level)"], {"(top level)": [""]}
    nodes = {"(top level)": schema}
    queue = ["(top level)"]
    while queue:
        name = queue.pop(0)
        node = nodes[name]
        for key, spec in node.get("properties", {}).items():
            for ref in dict.fromkeys(_refs(spec)):
                is_list = spec.get("type") == "array" or any(s.get("type") == "array" for s in spec.get("anyOf", []))
                for parent in paths[name]:
                    path = (f"{parent}." if parent else "") + key + ("[]" if is_list else "")
                    paths.setdefault(ref, [])
                    if path not in paths[ref]:
                        paths[ref].append(path)
                if ref not in nodes:
                    nodes[ref] = defs[ref]
                    order.append(ref)
                    queue.append(ref)
    for name in defs:  # anything not reachable from the top level still gets its section
        if name not in nodes:
            nodes[name], paths[name] = defs[name], []
            order.append(name)
    return [(name, nodes[name], paths[name]) for name in order]


def render_schema_reference(schema: dict, level: int = 3) -> str:
    """Markdown: one section (a heading of ``level``) per object of the schema, one table row per key."""
    out = []
    for name, node, where in schema_sections(schema):
        out.append(f"{'#' * level} {name}\n")
        if where and where != [""]:
            out.append("At " + ", ".join(f"`{p}`" for p in where) + ".\n")
        if node.get("description"):
            out.append(_cell(node["description"]) + "\n")
        required = set(node.get("required", []))
        props = node.get("properties", {})
        if not props:
            out.append(f"Type: {_type(node)}.\n")
            continue
        out.append("| key | type | default | description |\n|---|---|---|---|")
        for key, spec in props.items():
            req = " (required)" if key in required else ""
            out.append(f"| `{key}`{req} | {_cell(_type(spec))} | {_default(spec)} | {_cell(spec.get('description', ''))} |")
        out.append("")
        alternatives = [alt.get("required") for alt in node.get("oneOf", [])]
        if alternatives and all(alternatives):
            out.append("Exactly one of " + " or ".join("+".join(f"`{k}`" for k in keys) for keys in alternatives)
                       + " is given.\n")
    return "\n".join(out)


# --- benchmarks ----------------------------------------------------------------------------------

def _number(value) -> str:
    if isinstance(value, bool) or value is None:
        return "–" if value is None else str(value)
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list):
        return f"{len(value)} values"
    return _cell(value)


def _rows_table(rows: list[dict]) -> str:
    keys = list(dict.fromkeys(k for r in rows for k in r if k != "package"))
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(_number(r.get(k)) for k in keys) + " |")
    return "\n".join(lines)


def render_benchmarks(folder: Path = BENCHMARK_RESULTS) -> str:
    """Markdown: every benchmark record, newest first within each benchmark."""
    records = [json.loads(p.read_text()) | {"_file": p.name} for p in sorted(folder.glob("*.json"))]
    if not records:
        return "No benchmark record yet: run one of the commands above.\n"
    out = []
    for bench in sorted({r["benchmark"] for r in records}):
        out.append(f"### `{bench}`\n")
        for rec in sorted((r for r in records if r["benchmark"] == bench), key=lambda r: r["date"], reverse=True):
            m = rec.get("machine", {})
            out.append(f"**{rec['date']}**, revision `{rec['revision']}`, `{rec['command']}`  \n"
                       f"machine: {m.get('node', '?')}, {m.get('cpus', '?')} CPUs, {m.get('system', '?')} "
                       f"{m.get('machine', '')}, Python {m.get('python', '?')}, CasADi {m.get('casadi', '?')} "
                       f"(`benchmarks/results/{rec['_file']}`)\n")
            for section in rec["sections"]:
                out.append(f"*{_cell(section['title'])}*\n")
                out.append(_rows_table(section["rows"]) + "\n")
            for line in rec.get("summary", []):
                out.append(f"- {_cell(line)}")
            out.append("")
    return "\n".join(out)


# --- results -------------------------------------------------------------------------------------

def render_paper_claims(path: Path = RESULTS / "paper" / "claims.json") -> str:
    claims = json.loads(path.read_text())["claims"]
    lines = ["| # | claim | paper | ours | verdict |", "|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        lines.append(f"| {i} | {_cell(c['claim'])} | {_cell(c['paper'])} | {_cell(c['ours'])} | **{c['verdict']}** |")
    lines.append("")
    for i, c in enumerate(claims, 1):
        lines.append(f"{i}. **{_cell(c['claim'])}**: {_cell(c['why'])}")
    return "\n".join(lines) + "\n"


def render_job_results(results: Path = RESULTS) -> str:
    lines = ["| job | planner | cycle [s] | welding [s] | transits [s] | joint peak | wheel peak | seam error max [mm] "
             "| torch clearance |", "|---|---|---|---|---|---|---|---|---|"]
    for job in JOBS:
        base = json.loads((results / job / "baseline" / "summary.json").read_text())
        for planner in ("baseline", "optimized"):
            s = json.loads((results / job / planner / "summary.json").read_text())
            change = s["transit_time_s"] / base["transit_time_s"] - 1.0
            transit = f"{s['transit_time_s']:.2f}" + (f" ({change:+.0%})" if planner != "baseline" else "")
            lines.append(f"| `{job}` | {planner} | {s['cycle_time_s']:.2f} | {s['welding_time_s']:.2f} | "
                         f"{transit} | {s['peak_joint_torque_normalized']:.4f} | "
                         f"{s['peak_wheel_torque_normalized']:.4f} | {s['seam_error_m']['max'] * 1e3:.3f} | "
                         f"{'ok' if s['torch_clearance_ok'] else 'violated'} |")
    return "\n".join(lines) + "\n"


def render_speed_answers(results: Path = RESULTS) -> str:
    out = []
    for readme in sorted(results.glob("*/study_speed/README.md")):
        answer = next((line for line in readme.read_text().splitlines() if line.startswith("**Answer:**")), None)
        if answer:
            out.append(f"- `{readme.parent.parent.name}`: {answer.removeprefix('**Answer:**').strip()}")
    return "\n".join(out) + "\n"


def decision_records(folder: Path = DECISIONS) -> list[tuple[str, str, str]]:
    """(file name, title, date) of every decision record, in number order."""
    found = []
    for p in sorted(folder.glob("[0-9][0-9][0-9][0-9]-*.md")):
        text = p.read_text()
        title = next((line[2:] for line in text.splitlines() if line.startswith("# ")), p.stem)
        date = re.search(r"^Date: (\S+)", text, re.M)
        found.append((p.name, title, date.group(1) if date else ""))
    return found


def render_decisions(folder: Path = DECISIONS) -> str:
    lines = ["| record | date |", "|---|---|"]
    lines += [f"| [{_cell(title)}]({name}) | {date} |" for name, title, date in decision_records(folder)]
    return "\n".join(lines) + "\n"


RENDERERS = {
    "schema-reference": lambda: render_schema_reference(json.loads(SCHEMA.read_text())),
    "benchmarks": render_benchmarks,
    "paper-claims": render_paper_claims,
    "job-results": render_job_results,
    "speed-answers": render_speed_answers,
    "decisions": render_decisions,
}


def render_markers(markdown: str) -> str:
    """``markdown`` with every generated-part marker replaced by its part."""
    return MARKER.sub(lambda m: RENDERERS[m.group(1)](), markdown)


# --- MkDocs events -------------------------------------------------------------------------------

def on_page_markdown(markdown, page, config, files, **kwargs):
    return render_markers(markdown)


ROLE = re.compile(r":(?:class|func|meth|data|mod|attr|exc|obj):(?=<code>)")


def on_page_content(html, page, config, files, **kwargs):
    """The docstrings' Sphinx roles (``:class:`Plan```) shown as their code alone."""
    return ROLE.sub("", html)


def on_files(files, config, **kwargs):
    from mkdocs.structure.files import File

    for rel in RESULT_IMAGES:
        files.append(File.generated(config, f"assets/results/{rel}", abs_src_path=str(RESULTS / rel)))
    return files
