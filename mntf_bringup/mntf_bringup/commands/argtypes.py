"""argparse value types with ranges: a value out of range is a usage error (exit 2, one line).

Also refuses NaN and infinity, which ``float`` accepts and which no option here means.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import TypeAlias

# What ``ArgumentParser.add_subparsers`` returns, as every command's ``add_parser`` receives it.
SubParsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def _number(kind: type[float] | type[int], lo: float | None, lo_open: bool, what: str) -> Callable[[str], float | int]:
    def parse(text: str) -> float | int:
        try:
            value: float | int = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not {'an integer' if kind is int else 'a number'}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"'{text}' is not a finite number")
        if lo is not None and (value <= lo if lo_open else value < lo):
            raise argparse.ArgumentTypeError(f"'{text}': must be {what}")
        return value

    parse.__name__ = f"{kind.__name__} ({what})"
    return parse


positive = _number(float, 0.0, True, "greater than 0")
non_negative = _number(float, 0.0, False, "0 or more")
positive_int = _number(int, 0, True, "1 or more")
non_negative_int = _number(int, 0, False, "0 or more")
