"""Parameter declaration from frozen dataclasses (descriptors, ranges, read-only)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from rcl_interfaces.msg import ParameterType

from mntf_common.params import descriptor_for, param, parameter_names


@dataclass(frozen=True)
class Example:
    radius: float = param(0.3, "Robot radius [m]", lo=0.0, hi=2.0)
    count: int = param(4, "Worker threads", lo=1, hi=8)
    name: str = param("map", "Frame")
    gains: tuple[float, ...] = param((1.0, 2.0), "Gains [1]")


def test_descriptors_carry_type_range_and_read_only() -> None:
    d = descriptor_for(Example, "radius")
    assert d.type == ParameterType.PARAMETER_DOUBLE
    assert d.read_only
    assert "[m]" in d.description
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (0.0, 2.0)
    assert descriptor_for(Example, "count").integer_range[0].to_value == 8
    assert descriptor_for(Example, "gains").type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert parameter_names(Example) == ["radius", "count", "name", "gains"]


def test_mutable_defaults_are_refused() -> None:
    with pytest.raises(TypeError, match="tuple"):
        param([1.0], "no lists")
