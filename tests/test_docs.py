"""Generated documentation is current."""

from __future__ import annotations

import importlib.util
from pathlib import Path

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
