"""The stack definition (config/stack.yaml) and the command line of each node process.

One YAML describes every node the stack can run: package, executable (= node name), the
namespace it lives in, its remaps, and the launcher arguments its parameters take
(placeholders ``{world}``, ``{bundle}``, ``{out}``). ``mntf launch`` and the ros2 launch file
shipped for the robot both read it, so they cannot drift apart.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mntf_bringup.errors import StackError, UsageError


@dataclass(frozen=True)
class StackNode:
    name: str  # node name = executable name
    package: str
    namespace: str = ""  # relative to the launch namespace
    remaps: tuple[tuple[str, str], ...] = ()  # (from, to); a leading '/' is relative to the launch namespace
    params: tuple[tuple[str, str], ...] = ()  # (name, template) filled from launch arguments
    requires: tuple[str, ...] = ()  # launch arguments the node cannot start without


@dataclass(frozen=True)
class Stack:
    nodes: dict[str, StackNode] = field(default_factory=dict)
    presets: dict[str, tuple[str, ...]] = field(default_factory=dict)


def load_stack(path: str | os.PathLike[str]) -> Stack:
    p = Path(path)
    try:
        raw = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise StackError(f"{p}: cannot read stack definition ({exc})") from None
    if not isinstance(raw, dict) or not isinstance(raw.get("nodes"), dict):
        raise StackError(f"{p}: a stack definition needs a 'nodes' mapping")
    nodes: dict[str, StackNode] = {}
    for name, spec in raw["nodes"].items():
        if not isinstance(spec, dict) or "package" not in spec:
            raise StackError(f"{p}: node '{name}' needs a 'package'")
        nodes[name] = StackNode(
            name=name,
            package=str(spec["package"]),
            namespace=str(spec.get("namespace", "")).strip("/"),
            remaps=tuple((str(k), str(v)) for k, v in (spec.get("remaps") or {}).items()),
            params=tuple((str(k), str(v)) for k, v in (spec.get("params") or {}).items()),
            requires=tuple(str(r) for r in (spec.get("requires") or ())),
        )
    presets = {str(k): tuple(str(n) for n in v) for k, v in (raw.get("presets") or {}).items()}
    for preset, members in presets.items():
        for m in members:
            if m not in nodes:
                raise StackError(f"{p}: preset '{preset}' names unknown node '{m}'")
    return Stack(nodes=nodes, presets=presets)


def resolve_selection(stack: Stack, names: list[str]) -> list[StackNode]:
    """Node names and preset names -> the nodes to start, in stack order, without repeats."""
    wanted: set[str] = set()
    for n in names:
        if n in stack.presets:
            wanted.update(stack.presets[n])
        elif n in stack.nodes:
            wanted.add(n)
        else:
            known = ", ".join(sorted(set(stack.nodes) | set(stack.presets)))
            raise UsageError(f"unknown node or preset '{n}' (known: {known})")
    return [node for name, node in stack.nodes.items() if name in wanted]


def _join_ns(*parts: str) -> str:
    segs = [s.strip("/") for s in parts if s and s.strip("/")]
    return "/" + "/".join(segs)


def fill_template(template: str, args: Mapping[str, Any]) -> str:
    try:
        return template.format(**args)
    except KeyError as exc:
        raise StackError(f"parameter template '{template}' needs launch argument {exc}") from None


def typed_override(node: str, key: str, value: str, hints: Mapping[str, Any]) -> str:
    """A ``-p key:=value`` value that ROS reads as the declared type of ``key``.

    ROS parses a command-line value as YAML: ``8`` becomes an integer that a float parameter
    refuses, and ``2024`` an integer that a string parameter refuses, and either stops the
    node. ``hints`` maps parameter names to their Python types (the node's config dataclass);
    an unknown name or a value of the wrong kind is a UsageError naming both."""
    if key == "use_sim_time":
        hint: Any = bool
    elif key in hints:
        hint = hints[key]
    else:
        raise UsageError(f"node '{node}' has no parameter '{key}' (known: {', '.join(sorted(hints))})")
    try:
        parsed = yaml.safe_load(value) if value.strip() else ""
    except yaml.YAMLError:
        parsed = value
    wrong = UsageError(f"{node}.{key}:={value}: expected {getattr(hint, '__name__', str(hint))}")
    if hint is str:
        return "'" + value.replace("'", "''") + "'"
    if hint is float:
        if isinstance(parsed, bool) or not isinstance(parsed, (int, float)):
            raise wrong
        return repr(float(parsed))
    if hint is int:
        if isinstance(parsed, bool) or not isinstance(parsed, int):
            raise wrong
        return str(parsed)
    if hint is bool:
        if not isinstance(parsed, bool):
            raise wrong
        return "true" if parsed else "false"
    if not isinstance(parsed, list):
        raise wrong
    return value  # arrays: YAML lists as given


@dataclass(frozen=True)
class NodeLaunch:
    name: str
    argv: tuple[str, ...]
    namespace: str  # fully qualified


def node_command(
    node: StackNode,
    executable: str,
    params_files: tuple[str, ...],
    args: Mapping[str, Any],
    launch_namespace: str = "",
    overrides: Mapping[str, str] | None = None,
    extra_remaps: tuple[tuple[str, str], ...] = (),
    hints: Mapping[str, Any] | None = None,
    extra_params_files: tuple[str, ...] = (),
) -> NodeLaunch:
    """The argv that starts ``node`` as its own process with its YAML, remaps and overrides.

    ``hints``: the node's parameter types; overrides are then checked and typed
    (:func:`typed_override`)."""
    for req in node.requires:
        if not args.get(req):
            raise UsageError(f"node '{node.name}' needs --{req}")
    ns = _join_ns(launch_namespace, node.namespace)
    argv = [executable, "--ros-args", "-r", f"__node:={node.name}", "-r", f"__ns:={ns}"]
    # The node's own YAML first, the user's files after it: a later file wins.
    for f in (*params_files, *extra_params_files):
        argv += ["--params-file", f]
    for key, template in node.params:
        value = fill_template(template, args)
        if value != "":
            argv += ["-p", f"{key}:={value}"]
    for key, value in (overrides or {}).items():
        typed = typed_override(node.name, key, value, hints) if hints is not None else value
        argv += ["-p", f"{key}:={typed}"]
    for src, dst in (*node.remaps, *extra_remaps):
        target = _join_ns(launch_namespace, dst) if dst.startswith("/") else dst
        argv += ["-r", f"{src}:={target}"]
    return NodeLaunch(node.name, tuple(argv), ns)
