"""mntf_common.core.heap: freed heap memory goes back to the OS (glibc's malloc_trim and
mmap threshold)."""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

import pytest

from mntf_common.core.heap import HeapTrimmer, resident_memory


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="malloc_trim is glibc's")
def test_freed_heap_chunks_leave_the_resident_memory() -> None:
    trimmer = HeapTrimmer()
    assert trimmer.available
    trimmer.trim()
    # 160 MB in 64 KB chunks (under the mmap threshold: from the heap), one more chunk after
    # them so that the top of the heap stays in use and free() cannot shrink it.
    chunks = [bytearray(64 * 1024) for _ in range(2560)]
    keeper = bytearray(64 * 1024)
    for c in chunks:
        c[::4096] = b"\1" * len(c[::4096])  # touch every page
    del chunks
    before = _rss_mb()
    assert trimmer.trim()
    after = _rss_mb()
    assert before - after > 100.0, (before, after)
    del keeper
    assert isinstance(trimmer.trim(), bool)  # again: nothing or little left, no error


_FRAGMENTS = """
import sys
import numpy as np
from mntf_common.core.heap import map_large_allocations, resident_memory
if sys.argv[1] == "pinned":
    assert map_large_allocations()
big = np.ones(20 << 17)  # 20 MB, freed: glibc raises its mmap threshold to that size
del big
before = resident_memory().rss
arrays = [np.ones(1 << 20) for _ in range(10)]  # 8 MB each, all but the last freed
last = arrays[-1]
del arrays
print((resident_memory().rss - before) / 2**20)
"""


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="mallopt's threshold is glibc's")
def test_pinned_mmap_threshold_returns_each_large_array_when_freed() -> None:
    """Unpinned, the 8 MB arrays come from the heap after a 20 MB one was freed, and the last
    one keeps the other nine resident; pinned, each had its own mapping: only the last stays.
    (A fresh interpreter per case: the threshold is the process's.)"""

    def grown(case: str) -> float:
        out = subprocess.run([sys.executable, "-c", _FRAGMENTS, case], capture_output=True, text=True, check=True)
        return float(out.stdout.strip())

    assert grown("default") > 60.0
    assert grown("pinned") < 20.0


def test_resident_memory_follows_what_the_process_touches(tmp_path: Path) -> None:
    before = resident_memory()
    assert before is not None and 0 < before.rss <= before.peak
    block = bytearray(64 * 2**20)
    block[::4096] = b"\1" * len(block[::4096])
    after = resident_memory()
    assert after is not None and after.rss >= before.rss + 60 * 2**20 and after.peak >= after.rss
    del block
    # Where the kernel reports nothing usable: None, not an error.
    assert resident_memory(tmp_path / "absent") is None
    (tmp_path / "status").write_text("Name:\tx\nVmRSS:\t12 kB\n")
    assert resident_memory(tmp_path / "status") is None
    (tmp_path / "status").write_text("VmHWM:\t20 kB\nVmRSS:\t12 kB\n")
    assert resident_memory(tmp_path / "status") == type(before)(12 * 1024, 20 * 1024)
