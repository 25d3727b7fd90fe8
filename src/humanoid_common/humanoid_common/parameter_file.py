"""ROS 2 parameter files (the YAML `--params-file` reads) read outside ROS: by the motor map,
the simulator's training configuration, the evaluation and the estimator's offline replay,
so a node's file is read one way whether a node or a tool reads it (no ROS imports)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

WILDCARD = "/**"  # the section every node reads


def read_parameter_file(path: Path, node_name: str | None = None) -> dict[str, Any]:
    """The `ros__parameters` a node gets from the file, nested as written: the wildcard
    section, then the node's own (`name` or `/name`) over it, key by key at the top level.
    ValueError naming the file when it is not a parameter file."""
    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as err:
        raise ValueError(f"{path}: not YAML: {err}") from err
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: expected sections of 'ros__parameters', got {type(raw).__name__}")
    sections = [WILDCARD] + ([node_name, f"/{node_name}"] if node_name else [])
    found = [raw[s] for s in sections if s in raw]
    if not found:
        raise ValueError(f"{path}: no {' or '.join(repr(s) for s in sections)} section")
    values: dict[str, Any] = {}
    for section in found:
        params = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(params, dict):
            raise ValueError(f"{path}: a section without a 'ros__parameters' mapping")
        values.update(params)
    return values


def flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'terrain': {'kind': 'flat'}} -> {'terrain.kind': 'flat'} (how ROS names nested parameters)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out
