"""Progress of long commands: a refreshed line on a terminal, plain periodic lines in a file.

``mntf explore`` and ``mntf demo`` run for minutes (exploring, training the comparison
network, saving the bundle). On a terminal one status line is redrawn in place (``\\r``) and
each long phase gets a tqdm bar; when the output goes to a file or a pipe a ``\\r`` line would
pile up as one endless line, so a plain line is written every ``period`` seconds instead.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO


class StatusLine:
    def __init__(
        self,
        stream: TextIO | None = None,
        period: float = 10.0,  # [s] between two plain lines when not on a terminal
        quiet: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.stream = stream if stream is not None else sys.stdout
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.period = period
        self.quiet = quiet
        self._clock = clock
        self._last = -float("inf")
        self._drawn = False

    def show(self, text: str, force: bool = False) -> None:
        """The current status: redrawn on a terminal, a line every ``period`` otherwise."""
        if self.quiet:
            return
        if self.tty:
            self.stream.write("\r" + text[:200].ljust(200))
            self._drawn = True
        else:
            now = self._clock()
            if not force and now - self._last < self.period:
                return
            self._last = now
            self.stream.write(text + "\n")
        self.stream.flush()

    def end(self) -> None:
        """Close the redrawn line before other output."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False

    @contextmanager
    def phase(self, desc: str, total: float, unit: str = "s") -> Iterator[Callable[[float], None]]:
        """A long phase of known size: yields ``update(done)`` (absolute, in ``unit``)."""
        self.end()
        if self.quiet or total <= 0:
            yield lambda done: None
            return
        if self.tty:
            from tqdm import tqdm

            bar = tqdm(
                total=total,
                desc=desc,
                unit=unit,
                file=self.stream,
                bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} {unit}",
            )

            def update(done: float) -> None:
                bar.update(max(0.0, min(done, total) - bar.n))

            try:
                yield update
            finally:
                bar.close()
            return
        self.show(f"{desc}: starting ({total:.0f} {unit})", force=True)

        def line(done: float) -> None:
            self.show(f"{desc}: {done:.0f}/{total:.0f} {unit}")

        yield line
        self.show(f"{desc}: done", force=True)
