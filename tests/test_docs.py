"""Generated documentation is current."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_node_parameter_table_is_current() -> None:
    spec = importlib.util.spec_from_file_location("gen_node_params", ROOT / "scripts" / "gen_node_params.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (ROOT / "docs" / "node_parameters.md").read_text() == mod.render(), (
        "docs/node_parameters.md is stale: run .venv/bin/python scripts/gen_node_params.py"
    )


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_example_configs_name_only_real_parameters() -> None:
    """Every key of config/*.yaml is a parameter the node declares, and its value passes validation."""
    import dataclasses

    import yaml

    from sava_ros.models.params import PlantParams, from_dict

    spec = importlib.util.spec_from_file_location("gen_node_params", ROOT / "scripts" / "gen_node_params.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    declared = {
        node: {row.split("`")[1] for cls, prefix in parts for row in mod.rows(cls, prefix)}
        for _, node, parts in mod.NODES
    }
    files = sorted((ROOT / "config").glob("*.yaml"))
    assert len(files) >= 3
    for path in files:
        doc = yaml.safe_load(path.read_text())
        shared = _flatten(doc.get("/**", {}).get("ros__parameters", {}))
        from_dict(PlantParams, yaml.safe_load(yaml.safe_dump(_unflatten(shared))))  # validates the values
        for section, body in doc.items():
            if section == "/**":
                continue
            node = section.lstrip("/")
            keys = set(_flatten(body["ros__parameters"]))
            assert keys <= declared[node], (path.name, sorted(keys - declared[node]))
            run_cls = next(cls for _, n, parts in mod.NODES if n == node for cls, p in parts[:1])
            run_keys = {f.name for f in dataclasses.fields(run_cls)}
            run_cls(**{k: v for k, v in _flatten(body["ros__parameters"]).items() if k in run_keys})


def _unflatten(flat: dict) -> dict:
    out: dict = {}
    for key, value in flat.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


# ------------------------------------------------------------------ docs are manuals, not lab notebooks

DOCS = ROOT / "docs"
#: Being rewritten or generated elsewhere; the figure rule does not apply to them yet.
FIGURE_RULE_EXCLUDED = frozenset({"ros_runtime.md", "interfaces.md", "node_parameters.md"})
#: How many lines above a table may hold the command that regenerates it.
COMMAND_WINDOW = 15
#: How many lines around a timing table may state the machine load it was measured at.
LOAD_WINDOW = 15
#: A header cell that says the table holds measured numbers: a percentage, a rate or a time unit.
MEASURED_HEADER = re.compile(
    r"%|\bmeasured\b|msg/s|/s\b|\breal[- ]time\b|\[(?:s|ms|µs|us|ns|min|Hz)\]|\b(?:ms|µs|Hz)\b"
)
#: ...and of those, a timing (a duration or a rate): it must also state the machine load.
TIMING_HEADER = re.compile(r"msg/s|/s\b|\breal[- ]time\b|\[(?:s|ms|µs|us|ns|min)\]|\b(?:ms|µs)\b")
#: A backticked command a reader can run.
COMMAND = re.compile(r"`(?:sava |\.venv/bin/|scripts/|python)[^`]*`")
_HEX = r"(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}"
#: A commit hash in backticks or parentheses, or after the word "commit".
COMMIT_HASH = re.compile(rf"(?<=[`(])\b{_HEX}\b|\b{_HEX}\b(?=[`)])|\bcommits? {_HEX}\b")


def unsourced_tables(text: str) -> list[str]:
    """Header rows of the measured-figure tables in ``text`` that no command (and, for a timing, no
    machine load) stands beside."""
    lines = text.splitlines()
    out = []
    for i, line in enumerate(lines):
        if not line.startswith("|") or (i > 0 and lines[i - 1].startswith("|")):
            continue
        if not MEASURED_HEADER.search(line):
            continue
        before = lines[max(0, i - COMMAND_WINDOW) : i]
        if not any(COMMAND.search(b) for b in before):
            out.append(f"line {i + 1}: no `command` within {COMMAND_WINDOW} lines above: {line}")
            continue
        end = next((j for j in range(i, len(lines)) if not lines[j].startswith("|")), len(lines))
        near = lines[max(0, i - LOAD_WINDOW) : end + LOAD_WINDOW]
        if TIMING_HEADER.search(line) and not any(re.search(r"\bload\b", n) for n in near):
            out.append(f"line {i + 1}: a timing without the machine load it was measured at: {line}")
    return out


def test_the_figure_rule_finds_what_it_should() -> None:
    sourced = (
        "Measured with `.venv/bin/python benchmarks/b.py` at load 1.2:\n\n| step | time [s] |\n|---|---|\n| a | 1 |\n"
    )
    assert unsourced_tables(sourced) == []
    assert unsourced_tables(sourced.replace("`.venv/bin/python benchmarks/b.py`", "the benchmark"))
    assert unsourced_tables(sourced.replace(" at load 1.2", ""))  # a timing names its machine load
    assert unsourced_tables("| fault | measured |\n|---|---|\n")
    assert unsourced_tables("| field | default | reason |\n|---|---|---|\n") == []  # not a measurement
    assert COMMIT_HASH.search("(fixed by 10acd40)") and COMMIT_HASH.search("commit 64717ee8, Oct")
    assert COMMIT_HASH.search("see `2005ddd`") and not COMMIT_HASH.search("G_d = 262144e-6 m^3")
    assert not COMMIT_HASH.search("check value 0xCBF43926 (`786432` bytes)")


@pytest.mark.parametrize("name", sorted(p.name for p in DOCS.glob("*.md") if p.name not in FIGURE_RULE_EXCLUDED))
def test_every_measured_table_names_its_command(name: str) -> None:
    assert unsourced_tables((DOCS / name).read_text()) == []


@pytest.mark.parametrize("path", [*sorted(DOCS.glob("*.md")), ROOT / "README.md"], ids=lambda p: p.name)
def test_no_commit_hashes_in_the_manuals(path: Path) -> None:
    """History (which commit changed what) belongs in CHANGELOG.md, not in the manuals."""
    hits = [m.group(0) for m in COMMIT_HASH.finditer(path.read_text())]
    assert hits == [], f"{path.name}: commit hashes {hits}; move that history to CHANGELOG.md"
