"""Map bundles: everything the planner needs to serve plans at once, in one directory.

Layout (format 2)::

    BUNDLE/
      manifest.json          format, writer, versions, world, robot radius, counts, field config,
                             each subnetwork's checkpoint name and SHA-256
      map.yaml, map.png      the occupancy map (map_server trinary format)
      rooms.png              16-bit room labels, same size as the map (0 = no room)
      graph.json             entry points, edges with weights, room -> subnetwork
      subnetworks/subnetwork_NNN.safetensors   one checkpoint per subnetwork (weights + config)

A bundle is written into a hidden sibling directory, fsynced and renamed into place (an
existing bundle is moved aside first and removed after), so that a crash never leaves a
half-written bundle under the requested name. Only a directory whose manifest says this
product wrote it is ever replaced; anything else at the path is refused, not deleted.

A bundle is untrusted input: its manifest may name checkpoints only inside its own
``subnetworks/``, each must match the SHA-256 the manifest records, and checkpoints are
safetensors files (``mntf_fields.core.checkpoint``), never pickles.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mntf_common.core.files import fsync_dir, fsync_tree, inside, is_within, sha256_file
from mntf_common.core.grid import GridMap
from mntf_common.core.world import load_labels, load_world, save_labels, save_world
from mntf_common.errors import PathError, WorldError
from mntf_planner.core.hierarchical import DoorNode, RoomLayout
from mntf_planner.errors import BundleNotFound, InvalidBundle, RefusedPath

FORMAT = 2
MANIFEST = "manifest.json"
WRITER = "mntf"  # the manifest's "writer": a directory without it is not ours to replace
SUBNETWORKS = "subnetworks"


@dataclass(frozen=True, eq=False)
class BundleContent:
    grid: GridMap
    labels: npt.NDArray[np.int32]  # (rows, cols) room ids on the map's cells
    doors: tuple[DoorNode, ...]
    room_subnet: dict[int, int]  # room -> subnetwork (-1: none)
    edges: tuple[dict[str, Any], ...]  # {a, b, room, length [m], travel_time [s], predicted}
    checkpoints: dict[int, Path]  # subnetwork id -> checkpoint file
    info: dict[str, Any]  # free-form manifest entries (world name, robot radius, config, ...)

    @property
    def layout(self) -> RoomLayout:
        return RoomLayout(self.labels, self.doors, dict(self.room_subnet))


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for pkg in ("torch", "numpy", "scikit-fmm"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "?"
    return out


def is_bundle(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a directory holding a manifest this product wrote."""
    try:
        manifest = json.loads((Path(path) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(manifest, dict) and manifest.get("writer") == WRITER


def check_save_path(
    path: str | os.PathLike[str],
    protected: tuple[str | os.PathLike[str], ...] = (),
    root: str | os.PathLike[str] | None = None,
) -> Path:
    """Where ``save_bundle(path)`` may write, resolved; RefusedPath naming the rule otherwise.

    - an existing path must be a bundle written by this product (it is replaced);
    - nothing inside (or equal to) a ``protected`` directory (the bundle being served);
    - with ``root``, only inside it.
    """
    dest = Path(path).expanduser().resolve()
    if root is not None:
        try:
            dest = inside(root, dest)
        except PathError:
            raise RefusedPath(f"{dest}: outside the save root {Path(root).expanduser().resolve()}") from None
    for p in protected:
        if is_within(dest, p):
            raise RefusedPath(f"{dest}: inside the bundle being served ({Path(p).resolve()})")
        if is_within(p, dest):
            raise RefusedPath(f"{dest}: holds the bundle being served ({Path(p).resolve()})")
    if dest.exists() or dest.is_symlink():
        if not dest.is_dir():
            raise RefusedPath(f"{dest} exists and is not a directory")
        if not is_bundle(dest):
            raise RefusedPath(f"{dest} exists and is not a bundle written by mntf: refusing to replace it")
    return dest


def save_bundle(
    path: str | os.PathLike[str],
    content: BundleContent,
    protected: tuple[str | os.PathLike[str], ...] = (),
    root: str | os.PathLike[str] | None = None,
) -> Path:
    """Write ``content`` to the directory ``path`` atomically; returns its absolute path.

    ``protected`` and ``root`` as in :func:`check_save_path`."""
    dest = check_save_path(path, protected, root)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", suffix=".writing", dir=dest.parent))
    try:
        save_world(content.grid, tmp / "map.yaml")
        save_labels(content.labels, tmp / "rooms.png")
        graph = {
            "doors": [{"id": d.id, "x": d.x, "y": d.y, "rooms": list(d.rooms)} for d in content.doors],
            "edges": [dict(e) for e in content.edges],
            "room_subnet": {str(k): int(v) for k, v in sorted(content.room_subnet.items())},
        }
        (tmp / "graph.json").write_text(json.dumps(graph, indent=1))
        (tmp / SUBNETWORKS).mkdir()
        nets = []
        for nid, src in sorted(content.checkpoints.items()):
            name = f"subnetwork_{nid:03d}.safetensors"
            shutil.copyfile(src, tmp / SUBNETWORKS / name)
            rooms = sorted(r for r, n in content.room_subnet.items() if n == nid)
            nets.append(
                {
                    "id": nid,
                    "rooms": rooms,
                    "checkpoint": f"{SUBNETWORKS}/{name}",
                    "sha256": sha256_file(tmp / SUBNETWORKS / name),
                }
            )
        manifest = {
            "format": FORMAT,
            "writer": WRITER,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "versions": _versions(),
            "rooms": int(len({int(v) for v in np.unique(content.labels)} - {0})),
            "doors": len(content.doors),
            "subnetworks": nets,
            **{k: v for k, v in content.info.items() if k not in ("format", "writer", "subnetworks")},
        }
        with open(tmp / MANIFEST, "w", encoding="utf-8") as f:
            json.dump(manifest, f, indent=1)
        os.chmod(tmp, 0o755)
        fsync_tree(tmp)
        old = None
        if dest.exists():
            old = dest.with_name(f".{dest.name}.{os.getpid()}.old")
            os.replace(dest, old)
        os.replace(tmp, dest)
        fsync_dir(dest.parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def load_bundle(path: str | os.PathLike[str]) -> BundleContent:
    """Read a bundle; raises BundleNotFound / InvalidBundle naming the file and the problem."""
    root = Path(path).expanduser()
    if not root.is_dir():
        raise BundleNotFound(f"no bundle directory at {root}")
    try:
        manifest = json.loads((root / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidBundle(f"{root}: {MANIFEST} is missing (not a bundle, or an unfinished one)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidBundle(f"{root / MANIFEST}: unreadable ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        got = manifest.get("format") if isinstance(manifest, dict) else None
        why = " (format 1 held pickled checkpoints, which are never opened: rebuild it)" if got == 1 else ""
        raise InvalidBundle(f"{root}: bundle format {got!r}, this planner reads format {FORMAT}{why}")
    try:
        grid = load_world(root / "map.yaml", confine=True).grid
        labels = load_labels(root / "rooms.png", grid.data.shape)
        graph = json.loads((root / "graph.json").read_text(encoding="utf-8"))
        doors = tuple(
            DoorNode(int(d["id"]), float(d["x"]), float(d["y"]), tuple(int(r) for r in d["rooms"]))
            for d in graph["doors"]
        )
        room_subnet = {int(k): int(v) for k, v in graph["room_subnet"].items()}
        edges = tuple(graph.get("edges", []))
        checkpoints = {}
        for net in manifest.get("subnetworks", []):
            try:
                # Relative to subnetworks/ so that an absolute name or '..' leaves it.
                ck = inside(root / SUBNETWORKS, os.path.relpath(root / str(net["checkpoint"]), root / SUBNETWORKS))
            except PathError:
                raise InvalidBundle(
                    f"{root}: checkpoint {net['checkpoint']!r} of subnetwork {net['id']} lies outside {SUBNETWORKS}/"
                ) from None
            if not ck.is_file():
                raise InvalidBundle(f"{root}: checkpoint {net['checkpoint']} of subnetwork {net['id']} is missing")
            want = str(net.get("sha256", ""))
            if sha256_file(ck) != want:
                raise InvalidBundle(
                    f"{root}: checkpoint {net['checkpoint']} of subnetwork {net['id']} does not match the manifest's SHA-256"
                )
            checkpoints[int(net["id"])] = ck
    except WorldError as exc:
        raise InvalidBundle(f"{root}: {exc}") from None
    except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise InvalidBundle(f"{root}: malformed bundle ({type(exc).__name__}: {exc})") from None
    info = {k: v for k, v in manifest.items() if k not in ("format", "subnetworks")}
    return BundleContent(grid, labels, doors, room_subnet, edges, checkpoints, info)
