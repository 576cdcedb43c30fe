"""Run node processes side by side, stream their logs, and stop them all together.

Every node runs in its own process group so that Ctrl-C reaches it exactly once (through
:meth:`Supervisor.stop`), its output is prefixed with its name on the console and/or copied to
``LOG_DIR/<name>.log``, and when one exits without being asked to, the others are stopped and
the run ends non-zero naming it (:class:`mntf_bringup.errors.NodeDied`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TextIO

from mntf_bringup.errors import NodeDied
from mntf_common.core.lifetime import child_preexec


@dataclass
class _Proc:
    name: str
    popen: subprocess.Popen[bytes]
    reader: threading.Thread
    log: IO[bytes] | None


class Supervisor:
    def __init__(
        self,
        env: Mapping[str, str],
        log_dir: str | os.PathLike[str] | None = None,
        echo: bool = True,
        console: TextIO | None = None,
    ) -> None:
        self._env = dict(env)
        self._log_dir = Path(log_dir) if log_dir else None
        self._echo = echo
        self._console = console or sys.stdout
        self._procs: dict[str, _Proc] = {}
        self._stopping = False
        self._print_lock = threading.Lock()

    @property
    def names(self) -> list[str]:
        return list(self._procs)

    def pid(self, name: str) -> int:
        return int(self._procs[name].popen.pid)

    def log_path(self, name: str) -> Path | None:
        return None if self._log_dir is None else self._log_dir / f"{name}.log"

    def start(self, name: str, argv: Sequence[str], cwd: str | None = None) -> None:
        if name in self._procs:
            raise ValueError(f"a process named '{name}' already runs")
        log = None
        if self._log_dir is not None:
            self._log_dir.mkdir(parents=True, exist_ok=True)
            log = open(self._log_dir / f"{name}.log", "ab")  # noqa: SIM115 - closed by the reader
        popen = subprocess.Popen(
            list(argv),
            env=self._env,
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=child_preexec(),  # noqa: PLW1509 - only prctl and getppid run there
        )
        reader = threading.Thread(target=self._pump, args=(name, popen, log), daemon=True)
        self._procs[name] = _Proc(name, popen, reader, log)
        reader.start()

    def _pump(self, name: str, popen: subprocess.Popen[bytes], log: IO[bytes] | None) -> None:
        assert popen.stdout is not None
        for line in iter(popen.stdout.readline, b""):
            if log is not None:
                log.write(line)
                log.flush()
            if self._echo:
                with self._print_lock:
                    self._console.write(f"[{name}] {line.decode('utf-8', 'replace')}")
                    self._console.flush()
        if log is not None:
            log.close()

    def poll_dead(self) -> list[tuple[str, int]]:
        """Processes that have exited, with their return codes."""
        return [(p.name, rc) for p in self._procs.values() if (rc := p.popen.poll()) is not None]

    def check(self) -> None:
        """Raise NodeDied when a node exited on its own."""
        if self._stopping:
            return
        dead = self.poll_dead()
        if dead:
            name, rc = dead[0]
            raise NodeDied(f"node '{name}' exited unexpectedly with code {rc}")

    def wait(self, poll: float = 0.2, until: float | None = None) -> None:
        """Block until a node dies (NodeDied), Ctrl-C (KeyboardInterrupt) or ``until`` (monotonic)."""
        while until is None or time.monotonic() < until:
            self.check()
            time.sleep(poll)

    def stop(self, timeout: float = 10.0) -> dict[str, int]:
        """SIGINT every node, then SIGTERM and SIGKILL the ones still alive; return codes."""
        self._stopping = True
        # SIGTERM gets a long grace too: the recorder closes its bag then (index and rename).
        for sig, grace in ((signal.SIGINT, timeout), (signal.SIGTERM, 15.0), (signal.SIGKILL, 2.0)):
            alive = [p for p in self._procs.values() if p.popen.poll() is None]
            if not alive:
                break
            for p in alive:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.popen.pid, sig)
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline and any(p.popen.poll() is None for p in alive):
                time.sleep(0.05)
        codes = {}
        for p in self._procs.values():
            codes[p.name] = p.popen.wait()
            p.reader.join(timeout=2.0)
        return codes
