"""The DDS environment every ROS process started by mntf runs with.

Default DDS discovery multicasts on every network interface; this stack's launcher, its test
harness, its benchmarks and CI confine discovery to the loopback interface with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and give each run its own ``ROS_DOMAIN_ID``. Only
an explicit ``discovery_range`` argument (``mntf launch --discovery-range SUBNET`` on the
robot) widens it.

Two runs that drew the same id would see each other's nodes (one in a hundred for two runs
at once). A :class:`DomainLease` rules that out among mntf runs on one machine: an id is
picked only when its lock file (``<tmp>/mntf-ros-domains/<id>.lock``) takes an exclusive
``flock``, which the run holds until it ends; the kernel drops it when the process dies, so
no stale lease outlives a killed run.
"""

from __future__ import annotations

import fcntl
import os
import random
import stat
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")
MAX_DOMAIN_ID = 101  # highest id that is safe on every platform (ROS 2 docs, domain ids)
PICKED_IDS = range(1, MAX_DOMAIN_ID + 1)  # 0 is left to hand-started tools


def pick_domain_id(seed: int | None = None) -> int:
    """A domain id for one run, drawn in 1..101 (no lease: see :class:`DomainLease`)."""
    return random.Random(seed).choice(PICKED_IDS)


def explicit_domain_id(env: Mapping[str, str]) -> int | None:
    """``env``'s ROS_DOMAIN_ID when it is a valid id (a deliberate choice of the caller)."""
    existing = env.get("ROS_DOMAIN_ID", "")
    return int(existing) if existing.isdigit() and 0 <= int(existing) <= MAX_DOMAIN_ID else None


def default_lock_dir() -> Path:
    return Path(tempfile.gettempdir()) / "mntf-ros-domains"


class DomainLease:
    """A domain id and, when ``exclusive``, this process's lock on it among mntf runs."""

    def __init__(self, domain_id: int, fd: int | None) -> None:
        self.domain_id = domain_id
        self._fd = fd

    @property
    def exclusive(self) -> bool:
        return self._fd is not None

    @classmethod
    def take(
        cls,
        domain_id: int | None = None,
        lock_dir: Path | None = None,
        ids: Sequence[int] = PICKED_IDS,
        seed: int | None = None,
    ) -> DomainLease:
        """``domain_id`` (the caller's choice: kept, locked when free) or the first of ``ids``,
        in random order, that no other mntf run holds. When every id is held or no lock can be
        made (a read-only temporary directory), a random id without a lock, as before leases."""
        if domain_id is not None and not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise ValueError(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
        folder = lock_dir if lock_dir is not None else default_lock_dir()
        usable = _prepare(folder)
        if domain_id is not None:
            return cls(domain_id, _lock(folder, domain_id) if usable else None)
        order = list(ids)
        random.Random(seed).shuffle(order)
        for candidate in order if usable else ():
            fd = _lock(folder, candidate)
            if fd is not None:
                return cls(candidate, fd)
        return cls(random.Random(seed).choice(order), None)

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the only descriptor drops the flock
            self._fd = None

    def __del__(self) -> None:
        self.release()


def _prepare(folder: Path) -> bool:
    """Whether ``folder`` is a real directory for lock files, made when missing. It is shared
    by every user of the machine (DDS domains are machine-wide): sticky and world-writable like
    /tmp, and never a symbolic link."""
    try:
        try:
            folder.mkdir(mode=0o1777)
            os.chmod(folder, 0o1777)  # mkdir's mode is cut by the umask
        except FileExistsError:
            pass
        return stat.S_ISDIR(os.lstat(folder).st_mode)
    except OSError:
        return False


def _lock(folder: Path, domain_id: int) -> int | None:
    """A descriptor holding the exclusive flock of ``domain_id``'s lock file in ``folder``
    (:func:`_prepare`), or None: held by another run, or no lock file can be made. A lock file
    is never followed through a symbolic link."""
    try:
        fd = os.open(folder / f"{domain_id}.lock", os.O_RDONLY | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def ros_environment(
    base: Mapping[str, str] | None = None,
    domain_id: int | None = None,
    discovery_range: str = "LOCALHOST",
) -> dict[str, str]:
    """A copy of ``base`` (default: os.environ) with the DDS confinement applied.

    ``domain_id`` None keeps an explicit ROS_DOMAIN_ID of ``base`` (a deliberate choice of the
    caller, e.g. to reach the stack from another shell) and otherwise picks one for this run.
    """
    env = dict(os.environ if base is None else base)
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f"discovery range must be one of {DISCOVERY_RANGES}, got {discovery_range!r}")
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; never let it contradict the range
    if domain_id is None:
        domain_id = explicit_domain_id(env)
        if domain_id is None:
            domain_id = pick_domain_id()
    if not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env
