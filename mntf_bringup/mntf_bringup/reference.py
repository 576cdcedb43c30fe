"""The node parameter reference (docs/parameters.md), generated from the declarations.

``python -m mntf_bringup.reference > docs/parameters.md`` regenerates it; a test fails when the
file and the code disagree, so the table cannot drift.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
from pathlib import Path

from mntf_bringup import paths
from mntf_bringup.core.stack import load_stack


def _fmt(v: object) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, tuple):
        return "[" + ", ".join(repr(x) if isinstance(x, str) else str(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    return str(v).lower() if isinstance(v, bool) else str(v)


def render(stack_file: str | Path | None = None) -> str:
    stack = load_stack(stack_file or paths.stack_file())
    lines = [
        "# Node parameters",
        "",
        "Generated from each node's `NODE_CONFIG` by `python -m mntf_bringup.reference`; a test keeps",
        "it in step with the code. Defaults are also in `<package>/config/<node>.yaml` (top key",
        "`/**/<node>:`, so a copy reaches the node in any namespace). Parameters marked *live* accept",
        "`set_parameters` while the node runs; the others are read-only and refused with a reason.",
        "",
    ]
    for node in stack.nodes.values():
        module = importlib.import_module(f"{node.package}.nodes.{node.name}_node")
        cls = module.NODE_CONFIG
        ns = f"/{node.namespace}" if node.namespace else "/"
        lines += [
            f"## {node.name} ({node.package}, namespace `{ns}`)",
            "",
            "| parameter | default | range | live | description |",
            "| --- | --- | --- | --- | --- |",
        ]
        for f in dataclasses.fields(cls):
            lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
            rng = "" if lo is None and hi is None else f"{_fmt(lo)} .. {_fmt(hi)}"
            desc = str(f.metadata.get("description", "")).replace("|", "/")
            live = "*live*" if f.metadata.get("dynamic") else ""
            lines.append(f"| `{f.name}` | `{_fmt(f.default)}` | {rng} | {live} | {desc} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(render())
