"""Map bundles: everything the planner needs to serve plans at once, in one directory.

Layout (format 2)::

    BUNDLE/
      manifest.json          format, writer, versions, world, robot radius, counts, field config,
                             each subnetwork's checkpoint name and SHA-256
      map.yaml, map.png      the occupancy map (map_server trinary format)
      rooms.png              16-bit room labels, same size as the map (0 = no room)
      graph.json             entry points, edges with weights, room -> subnetwork
      segments.npz           optional: the roadmap's segments under their digests
                             (hierarchical.SegmentStore), so that loading rolls out nothing
      subnetworks/subnetwork_NNN.safetensors   one checkpoint per subnetwork (weights + config)

A bundle is written into a hidden sibling directory, fsynced and renamed into place (an
existing bundle is moved aside first and removed after), so that a crash never leaves a
half-written bundle under the requested name. Only a directory whose manifest says this
product wrote it is ever replaced; anything else at the path is refused, not deleted.

A bundle is untrusted input: its manifest may name checkpoints only inside its own
``subnetworks/``, each must match the SHA-256 the manifest records, and checkpoints are
safetensors files (``mntf_fields.core.checkpoint``), never pickles. ``segments.npz`` is read
without pickles (``allow_pickle=False``), must match the SHA-256 the manifest records, and
every array is checked for type, shape and consistency; its segments are checked against the
map again before the planner uses any of them.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mntf_common.core.files import fsync_dir, fsync_tree, inside, is_within, sha256_file
from mntf_common.core.grid import GridMap
from mntf_common.core.world import load_labels, load_world, save_labels, save_world
from mntf_common.errors import PathError, WorldError
from mntf_planner.core.hierarchical import DoorNode, RoomIds, RoomLayout, Segment, SegmentStore
from mntf_planner.errors import BundleNotFound, InvalidBundle, RefusedPath

FORMAT = 2
MANIFEST = "manifest.json"
WRITER = "mntf"  # the manifest's "writer": a directory without it is not ours to replace
SUBNETWORKS = "subnetworks"
SEGMENTS = "segments.npz"
SEGMENTS_MAX_BYTES = 1 << 30  # [bytes] uncompressed; larger is refused, not read


@dataclass(frozen=True, eq=False)
class BundleContent:
    grid: GridMap
    labels: RoomIds  # (rows, cols) room ids on the map's cells
    doors: tuple[DoorNode, ...]
    room_subnet: dict[int, int]  # room -> subnetwork (-1: none)
    edges: tuple[dict[str, Any], ...]  # {a, b, room, length [m], travel_time [s], predicted}
    checkpoints: dict[int, Path]  # subnetwork id -> checkpoint file
    info: dict[str, Any]  # free-form manifest entries (world name, robot radius, config, ...)
    segments: SegmentStore | None = None  # the roadmap's segments (None: not stored)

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
        stored = {}
        if content.segments is not None and len(content.segments):
            with open(tmp / SEGMENTS, "wb") as f:
                np.savez(f, allow_pickle=False, **segments_to_arrays(content.segments))
            stored = {"segments": {"file": SEGMENTS, "sha256": sha256_file(tmp / SEGMENTS)}}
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
            **stored,
            **{k: v for k, v in content.info.items() if k not in ("format", "writer", "subnetworks", "segments")},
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
        segments = _read_segments(root, manifest.get("segments"))
    except WorldError as exc:
        raise InvalidBundle(f"{root}: {exc}") from None
    except (OSError, KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
        raise InvalidBundle(f"{root}: malformed bundle ({type(exc).__name__}: {exc})") from None
    info = {k: v for k, v in manifest.items() if k not in ("format", "subnetworks", "segments")}
    return BundleContent(grid, labels, doors, room_subnet, edges, checkpoints, info, segments)


def _read_segments(root: Path, entry: object) -> SegmentStore | None:
    """The bundle's segment store, or None when the manifest names none. The file name is
    always ``segments.npz`` in the bundle's root, whatever the manifest says."""
    if entry is None:
        return None
    if not isinstance(entry, dict):
        raise InvalidBundle(f"{root}: the manifest's 'segments' entry is not an object")
    try:
        path = inside(root, SEGMENTS)  # a link out of the bundle is refused
    except PathError:
        raise InvalidBundle(f"{root}: {SEGMENTS} lies outside the bundle") from None
    if not path.is_file():
        raise InvalidBundle(f"{root}: {SEGMENTS} is named in the manifest but missing")
    if sha256_file(path) != str(entry.get("sha256", "")):
        raise InvalidBundle(f"{root}: {SEGMENTS} does not match the manifest's SHA-256")
    try:
        with zipfile.ZipFile(path) as z:
            size = sum(i.file_size for i in z.infolist())
        if size > SEGMENTS_MAX_BYTES:
            raise InvalidBundle(f"{root}: {SEGMENTS} unpacks to {size} bytes, over {SEGMENTS_MAX_BYTES}")
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise InvalidBundle(f"{root}: {SEGMENTS} unreadable ({type(exc).__name__}: {exc})") from None
    try:
        return segments_from_arrays(arrays)
    except ValueError as exc:
        raise InvalidBundle(f"{root}: {SEGMENTS}: {exc}") from None


def _ragged(points: list[npt.NDArray[np.float64]]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    offsets = np.zeros(len(points) + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(p) for p in points]) if points else []
    flat = np.vstack([np.asarray(p, np.float64).reshape(-1, 2) for p in points]) if points else np.zeros((0, 2))
    return offsets, np.asarray(flat, dtype=np.float64).reshape(-1, 2)


def segments_to_arrays(store: SegmentStore) -> dict[str, npt.NDArray[Any]]:
    """Plain arrays of a :class:`SegmentStore` (no objects, so no pickles)."""
    gk = sorted(store.grid)
    gp = [store.grid[k] for k in gk]
    g_off, g_pts = _ragged([np.zeros((0, 2)) if p is None else p for p in gp])
    pk = sorted(store.pairs)
    ps = [store.pairs[k] for k in pk]
    p_off, p_pts = _ragged([np.zeros((0, 2)) if sg is None else sg.points for sg in ps])

    def keys(ks: list[bytes]) -> npt.NDArray[np.uint8]:
        return np.frombuffer(b"".join(ks), dtype=np.uint8).reshape(len(ks), 16).copy()

    return {
        "grid_keys": keys(gk),
        "grid_found": np.array([p is not None for p in gp], dtype=bool),
        "grid_offsets": g_off,
        "grid_points": g_pts,
        "pair_keys": keys(pk),
        "pair_found": np.array([sg is not None for sg in ps], dtype=bool),
        "pair_neural": np.array([sg is not None and sg.neural for sg in ps], dtype=bool),
        "pair_fallback": np.array([sg is not None and sg.fallback for sg in ps], dtype=bool),
        "pair_room": np.array([0 if sg is None else sg.room for sg in ps], dtype=np.int64),
        "pair_cost": np.array([0.0 if sg is None else sg.cost for sg in ps], dtype=np.float64),
        "pair_time": np.array([math.nan if sg is None else sg.time for sg in ps], dtype=np.float64),
        "pair_offsets": p_off,
        "pair_points": p_pts,
    }


_SEGMENT_ARRAYS = {
    "grid_keys": (np.uint8, 2),
    "grid_found": (np.bool_, 1),
    "grid_offsets": (np.int64, 1),
    "grid_points": (np.float64, 2),
    "pair_keys": (np.uint8, 2),
    "pair_found": (np.bool_, 1),
    "pair_neural": (np.bool_, 1),
    "pair_fallback": (np.bool_, 1),
    "pair_room": (np.int64, 1),
    "pair_cost": (np.float64, 1),
    "pair_time": (np.float64, 1),
    "pair_offsets": (np.int64, 1),
    "pair_points": (np.float64, 2),
}


def _split(
    offsets: npt.NDArray[np.int64], points: npt.NDArray[np.float64], found: npt.NDArray[np.bool_], what: str
) -> list[npt.NDArray[np.float64] | None]:
    n = len(found)
    if offsets.shape != (n + 1,) or offsets[0] != 0 or offsets[-1] != len(points) or (np.diff(offsets) < 0).any():
        raise ValueError(f"{what}_offsets do not index {what}_points")
    if points.shape[1:] != (2,) or not np.isfinite(points).all():
        raise ValueError(f"{what}_points must be finite (N, 2) coordinates")
    counts = np.diff(offsets)
    if (counts[found] < 1).any() or (counts[~found] != 0).any():
        raise ValueError(f"{what}: a stored segment has no points, or a missing one has some")
    out: list[npt.NDArray[np.float64] | None] = []
    for i in range(n):
        out.append(points[offsets[i] : offsets[i + 1]].copy() if found[i] else None)
    return out


def segments_from_arrays(a: dict[str, npt.NDArray[Any]]) -> SegmentStore:
    """The store of :func:`segments_to_arrays`' output; ValueError naming what is wrong."""
    for name, (dtype, ndim) in _SEGMENT_ARRAYS.items():
        if name not in a:
            raise ValueError(f"array {name!r} is missing")
        if a[name].dtype != dtype or a[name].ndim != ndim:
            raise ValueError(f"array {name!r} is {a[name].dtype} with {a[name].ndim} dimensions")
    for kind in ("grid", "pair"):
        k = a[f"{kind}_keys"]
        if k.shape[1:] != (16,) or len(k) != len(a[f"{kind}_found"]):
            raise ValueError(f"{kind}_keys must be (N, 16), one per entry")
    n = len(a["pair_found"])
    if any(len(a[f"pair_{x}"]) != n for x in ("neural", "fallback", "room", "cost", "time")):
        raise ValueError("pair arrays differ in length")
    cost, time_ = a["pair_cost"], a["pair_time"]
    found = a["pair_found"]
    if not (np.isfinite(cost[found]).all() and (cost[found] >= 0).all()):
        raise ValueError("pair_cost must be finite and >= 0")
    if (~np.isnan(time_[found]) & ~(np.isfinite(time_[found]) & (time_[found] >= 0))).any():
        raise ValueError("pair_time must be NaN or finite and >= 0")
    store = SegmentStore()
    for key, pts in zip(
        a["grid_keys"], _split(a["grid_offsets"], a["grid_points"], a["grid_found"], "grid"), strict=True
    ):
        store.grid[key.tobytes()] = pts
    pair_pts = _split(a["pair_offsets"], a["pair_points"], found, "pair")
    for i, (key, pts) in enumerate(zip(a["pair_keys"], pair_pts, strict=True)):
        store.pairs[key.tobytes()] = (
            None
            if pts is None
            else Segment(
                pts,
                int(a["pair_room"][i]),
                neural=bool(a["pair_neural"][i]),
                fallback=bool(a["pair_fallback"][i]),
                cost=float(cost[i]),
                time=float(time_[i]),
            )
        )
    return store
