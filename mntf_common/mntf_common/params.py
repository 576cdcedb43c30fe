"""Declare a node's parameters from a frozen config dataclass, once, with descriptors.

Each config field carries its description (with unit) and optional range in its metadata,
built with :func:`param`. :func:`declare_config` declares every field as a ROS parameter (the
YAML file or command-line overrides set it at start-up) and returns the filled, frozen
dataclass the core gets. Fields marked ``dynamic=True`` may change while the node runs
(:func:`watch_config` hands the node a new config); the others are read-only, and rclpy refuses
``set_parameters`` on them with a reason.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from dataclasses import MISSING, field
from typing import TYPE_CHECKING, Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from mntf_common.errors import ConfigError

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T", bound="DataclassInstance")


def param(
    default: Any,
    description: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    dynamic: bool = False,
) -> Any:
    """A dataclass field with the metadata :func:`declare_config` turns into a descriptor.

    ``dynamic``: the node applies a new value while it runs (see :func:`watch_config`)."""
    meta = {"description": description, "lo": lo, "hi": hi, "dynamic": dynamic}
    if isinstance(default, list):
        raise TypeError("use a tuple default, never a mutable list")
    return field(default=default, metadata=meta)


_PTYPES: dict[Any, int] = {
    float: ParameterType.PARAMETER_DOUBLE,
    int: ParameterType.PARAMETER_INTEGER,
    bool: ParameterType.PARAMETER_BOOL,
    str: ParameterType.PARAMETER_STRING,
    tuple[float, ...]: ParameterType.PARAMETER_DOUBLE_ARRAY,
    tuple[int, ...]: ParameterType.PARAMETER_INTEGER_ARRAY,
    tuple[str, ...]: ParameterType.PARAMETER_STRING_ARRAY,
}


def parameter_names(cls: type) -> list[str]:
    """Names a config dataclass declares (what its YAML file must hold)."""
    return [f.name for f in dataclasses.fields(cls)]


def descriptor_for(cls: type, name: str) -> ParameterDescriptor:
    hints = typing.get_type_hints(cls)
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    ptype = _PTYPES.get(hints[name])
    if ptype is None:
        raise ConfigError(f"{cls.__name__}.{name}: unsupported parameter type {hints[name]}")
    desc = ParameterDescriptor(
        name=name,
        type=ptype,
        description=str(f.metadata.get("description", ""))
        + ("" if f.metadata.get("dynamic") else " (read-only while running)"),
        read_only=not f.metadata.get("dynamic", False),
    )
    lo, hi = f.metadata.get("lo"), f.metadata.get("hi")
    if lo is not None or hi is not None:
        if ptype == ParameterType.PARAMETER_DOUBLE:
            desc.floating_point_range = [
                FloatingPointRange(
                    from_value=float(lo if lo is not None else -1e300),
                    to_value=float(hi if hi is not None else 1e300),
                    step=0.0,
                )
            ]
        elif ptype == ParameterType.PARAMETER_INTEGER:
            desc.integer_range = [
                IntegerRange(
                    from_value=int(lo if lo is not None else -(2**62)),
                    to_value=int(hi if hi is not None else 2**62),
                    step=1,
                )
            ]
    return desc


# Parameters rclpy or rcl declare themselves, which a parameter file may set.
_BUILTIN = ("use_sim_time", "start_type_description_service")


def declare_config(node: Node, cls: type[T]) -> T:
    """Declare every field of ``cls`` on ``node`` and return the config read back.

    A value from a parameter file or the command line that names no declared parameter, has
    the wrong type or lies outside the declared range is a ConfigError naming the key (the
    node must not run with a default its operator thought replaced)."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    given = getattr(node, "_parameter_overrides", {})  # what rcl matched to this node's name
    unknown = sorted(k for k in given if k not in names and k not in _BUILTIN and not k.startswith("qos_overrides."))
    if unknown:
        raise ConfigError(
            f"{node.get_fully_qualified_name()}: unknown parameter{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(unknown)} (declared: {', '.join(sorted(names))})"
        )
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.default is MISSING:
            raise ConfigError(f"{cls.__name__}.{f.name} needs a default")
        default = list(f.default) if isinstance(f.default, tuple) else f.default
        try:
            node.declare_parameter(f.name, default, descriptor_for(cls, f.name))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise ConfigError(f"{node.get_fully_qualified_name()}: parameter '{f.name}': {exc}") from None
        value = node.get_parameter(f.name).value
        if hints[f.name] is float and isinstance(value, int):
            value = float(value)
        if isinstance(value, list):
            value = tuple(value)
        values[f.name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{cls.__name__}: {exc}") from exc


def watch_config(node: Node, cls: type[T], current: Callable[[], T], apply: Callable[[T], None]) -> None:
    """Accept ``set_parameters`` on the dynamic fields of ``cls``: ``apply`` gets the current
    config with the new values (typed as declared) and may refuse it with a ConfigError or
    ValueError, whose message becomes the refusal's reason. Read-only fields are refused by
    rclpy itself before this runs; parameters not in ``cls`` (use_sim_time) pass through."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for p in params:
            if p.name not in names:
                continue
            value = p.value
            if hints[p.name] is float and isinstance(value, int):
                value = float(value)
            if isinstance(value, list):
                value = tuple(value)
            changes[p.name] = value
        if not changes:
            return SetParametersResult(successful=True)
        try:
            apply(dataclasses.replace(current(), **changes))
        except (ConfigError, ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        node.get_logger().info("parameters changed: " + ", ".join(f"{k}={v}" for k, v in changes.items()))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
