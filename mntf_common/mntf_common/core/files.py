"""Files the stack writes and reads on behalf of others: confinement, digests, atomic writes.

Paths that arrive in a message, a service request or a manifest are untrusted: they are
resolved (symlinks followed) and must stay inside the directory they belong to; absolute paths
and ``..`` that leave it are refused. Files are written to a temporary name in the target's
directory, fsynced, renamed, and the directory fsynced, so that a crash leaves either the old
file or the new one, never a torn one.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from mntf_common.errors import PathError


def inside(root: str | os.PathLike[str], name: str | os.PathLike[str]) -> Path:
    """``root / name`` resolved; PathError when it lies outside ``root`` (after symlinks)."""
    base = Path(root).expanduser().resolve()
    raw = Path(name)
    target = raw.resolve() if raw.is_absolute() else (base / raw).resolve()
    if target != base and base not in target.parents:
        raise PathError(f"{name}: outside {base}")
    return target


def is_within(path: str | os.PathLike[str], root: str | os.PathLike[str]) -> bool:
    """True when ``path`` (resolved) is ``root`` or lies below it."""
    p = Path(path).expanduser().resolve()
    r = Path(root).expanduser().resolve()
    return p == r or r in p.parents


def move_aside(path: str | os.PathLike[str], tag: str) -> Path:
    """Rename ``path`` to ``<path>.<tag>-<local time>`` (``-1``, ``-2``, ... if taken) beside it,
    instead of deleting something a user may still want; returns the new path."""
    import time

    p = Path(path)
    stamp = time.strftime("%Y%m%dT%H%M%S")
    aside = p.with_name(f"{p.name}.{tag}-{stamp}")
    n = 1
    while aside.exists() or aside.is_symlink():
        aside = p.with_name(f"{p.name}.{tag}-{stamp}-{n}")
        n += 1
    os.replace(p, aside)
    return aside


def sha256_file(path: str | os.PathLike[str], chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def fsync_dir(path: str | os.PathLike[str]) -> None:
    """Make a rename inside ``path`` durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_tree(root: str | os.PathLike[str]) -> None:
    """fsync every file and directory below ``root`` (before renaming the tree into place)."""
    for dirpath, _dirs, files in os.walk(root):
        for name in files:
            fd = os.open(os.path.join(dirpath, name), os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        fsync_dir(dirpath)


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None], mode: int = 0o644) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, fsync it, rename it to
    ``path`` and fsync the directory. The temporary file is removed on any failure.
    ``mode``: the file's permissions (mkstemp's 0600 would keep shared maps from others)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, mode)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    fsync_dir(p.parent)
    return p


def atomic_write_bytes(path: str | os.PathLike[str], payload: bytes, mode: int = 0o644) -> Path:
    """:func:`atomic_write` of ``payload``."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            f.write(payload)

    return atomic_write(path, write, mode)
