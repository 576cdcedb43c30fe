"""``mntf launch``: start a chosen set of stack nodes as separate processes.

Builds each node's command line from config/stack.yaml (:mod:`mntf_bringup.core.stack`),
confines DDS to loopback with a per-run domain id that no other mntf run on the machine holds
(:mod:`mntf_bringup.core.ros_env`), and runs them under a :class:`~mntf_bringup.core.supervisor.Supervisor`.
"""

from __future__ import annotations

import os
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mntf_bringup import paths
from mntf_bringup.core.ros_env import DomainLease, explicit_domain_id, ros_environment
from mntf_bringup.core.stack import NodeLaunch, load_stack, node_command, resolve_selection
from mntf_bringup.core.supervisor import Supervisor
from mntf_bringup.errors import UsageError


@dataclass(frozen=True)
class LaunchOptions:
    nodes: tuple[str, ...]
    world: str = ""
    bundle: str = ""
    out: str = ""
    namespace: str = ""
    use_sim_time: bool = False
    # node -> {param: value} overrides, and (node, from, to) remaps
    overrides: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    remaps: tuple[tuple[str, str, str], ...] = ()
    domain_id: int | None = None
    discovery_range: str = "LOCALHOST"
    log_dir: str = ""
    echo: bool = True
    stack_file: str = ""
    params_files: tuple[str, ...] = ()  # given to every node after its own YAML


def parse_assignments(items: Sequence[str], what: str) -> dict[str, dict[str, str]]:
    """['planner.robot_radius:=0.25', ...] -> {'planner': {'robot_radius': '0.25'}}."""
    out: dict[str, dict[str, str]] = {}
    for item in items:
        head, sep, value = item.partition(":=")
        node, dot, key = head.partition(".")
        if not sep or not dot or not node or not key:
            raise UsageError(f"{what} '{item}' must look like NODE.NAME:=VALUE")
        out.setdefault(node, {})[key] = value
    return out


def parse_remaps(items: Sequence[str]) -> tuple[tuple[str, str, str], ...]:
    """['planner:map:=/other_map'] -> (('planner', 'map', '/other_map'),)."""
    out = []
    for item in items:
        head, sep, dst = item.partition(":=")
        node, colon, src = head.partition(":")
        if not sep or not colon or not node or not src or not dst:
            raise UsageError(f"remap '{item}' must look like NODE:FROM:=TO")
        out.append((node, src, dst))
    return tuple(out)


def parameter_types(package: str, name: str) -> dict[str, Any] | None:
    """The node's parameter names and Python types (its NODE_CONFIG), or None if it has none."""
    cls = paths.node_config(package, name)
    return typing.get_type_hints(cls) if cls is not None else None


def build_launches(opts: LaunchOptions) -> list[NodeLaunch]:
    stack = load_stack(opts.stack_file or paths.stack_file())
    selected = resolve_selection(stack, list(opts.nodes))
    names = {n.name for n in selected}
    for who in list(opts.overrides) + [r[0] for r in opts.remaps]:
        if who not in names:
            raise UsageError(f"override or remap for '{who}', which is not being launched")
    args = {
        "world": str(Path(opts.world).resolve()) if opts.world else "",
        "bundle": str(Path(opts.bundle).resolve()) if opts.bundle else "",
        "out": str(Path(opts.out).resolve()) if opts.out else "",
        "use_sim_time": "true" if opts.use_sim_time else "false",
    }
    launches = []
    for node in selected:
        params = paths.node_params_file(node.package, node.name)
        for f in opts.params_files:
            if not Path(f).is_file():
                raise UsageError(f"--params-file {f}: no such file")
        launches.append(
            node_command(
                node,
                str(paths.executable(node.package, node.name)),
                (str(params),) if params else (),
                args,
                opts.namespace,
                overrides=opts.overrides.get(node.name, {}),
                extra_remaps=tuple((s, d) for n, s, d in opts.remaps if n == node.name),
                hints=parameter_types(node.package, node.name),
                extra_params_files=opts.params_files,
            )
        )
    return launches


class Launch:
    """Context manager: the started processes; stops them on exit."""

    def __init__(self, opts: LaunchOptions) -> None:
        self.options = opts
        # Held until the launch ends: later runs on this machine pick another id.
        chosen = opts.domain_id if opts.domain_id is not None else explicit_domain_id(os.environ)
        self.lease = DomainLease.take(chosen)
        self.env = ros_environment(domain_id=self.lease.domain_id, discovery_range=opts.discovery_range)
        self.launches = build_launches(opts)
        self.supervisor = Supervisor(self.env, log_dir=opts.log_dir or None, echo=opts.echo)

    @property
    def domain_id(self) -> int:
        return int(self.env["ROS_DOMAIN_ID"])

    def __enter__(self) -> Launch:
        for launch in self.launches:
            self.supervisor.start(launch.name, launch.argv)
        return self

    def __exit__(self, *exc: object) -> None:
        self.supervisor.stop()
        self.lease.release()
