"""Fields of ``/proc/PID/status`` for the memory benchmarks (Linux): resident memory (VmRSS),
its high-water mark (VmHWM), the parent's pid (PPid)."""

from __future__ import annotations

from pathlib import Path


def status(pid: int | str = "self", keys: tuple[str, ...] = ("VmRSS", "VmHWM", "PPid")) -> dict[str, float]:
    """The number of each of ``keys`` (kB for the memory fields); {} when the process is gone."""
    out: dict[str, float] = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, value = line.partition(":")
            if key in keys:
                out[key] = float(value.split()[0])
    except (OSError, ValueError, IndexError):
        return {}
    return out


def memory_mb(key: str = "VmRSS", pid: int | str = "self") -> float:
    """[MB] one memory field of the process (nan when it is gone)."""
    return status(pid, (key,)).get(key, float("nan")) / 1024.0
