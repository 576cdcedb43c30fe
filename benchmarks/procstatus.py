"""Fields of ``/proc/PID/status`` for the memory benchmarks (Linux): resident memory (VmRSS),
its high-water mark (VmHWM), the parent's pid (PPid); and a process's CPU time from
``/proc/PID/stat``."""

from __future__ import annotations

import os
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


def cpu_seconds(pid: int | str = "self") -> float:
    """[s] CPU time the process has used, user + system, all its threads (nan when it is gone)."""
    try:
        # The command name (field 2) is in parentheses and may hold spaces: split after it.
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
        ticks = int(fields[11]) + int(fields[12])  # utime, stime: fields 14 and 15 of stat(5)
    except (OSError, ValueError, IndexError):
        return float("nan")
    return ticks / os.sysconf("SC_CLK_TCK")
