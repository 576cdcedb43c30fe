"""The node parameter reference (docs/parameters.md), generated from the declarations.

``python -m mntf_bringup.reference > docs/parameters.md`` regenerates it; a test fails when the
file and the code disagree, so the table cannot drift.
"""

from __future__ import annotations

import dataclasses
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
        "it in step with the code. Defaults are also in `<package>/config/<node>.yaml`.",
        "",
        "Parameter files use the top key `/**/<node>:`. ROS 2 matches a file's top key against the",
        "node's fully qualified name, so `planner:` would reach only a node at `/planner`, never",
        "`/mntf/planner` or `/robot1/mntf/planner`. Nav2 writes node names and rewrites them with the",
        "launch namespace (`RewrittenYaml`); the wildcard needs no rewriting, so the same file works",
        "through `mntf launch --params-file F`, the launch file's `params_file:=F` and a node started",
        "by hand with `--ros-args --params-file F`, under any `--ns`. An unknown key, a value of the",
        "wrong type or outside its range stops the node at start with one line naming the key.",
        "",
        "Parameters marked *live* accept `set_parameters` while the node runs (`ros2 param set`); the",
        "others are read-only and are refused with a reason.",
        "",
    ]
    for node in stack.nodes.values():
        cls = paths.node_config(node.package, node.name)
        if cls is None:
            continue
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
