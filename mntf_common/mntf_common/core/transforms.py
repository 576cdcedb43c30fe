"""A small tf buffer: the REP-105 tree (map -> odom -> base_link -> hesai_lidar), planar.

tf2_ros has no PyPI wheel, so the nodes keep the transforms they need here: every edge of the
tree (parent -> child, the child's pose in the parent) with its recent history, ``/tf_static``
edges without one. A lookup walks both frames up to their common ancestor and composes the
edges, each interpolated at the requested stamp (linear in x, y, z, shortest-arc in yaw), like
``tf2::BufferCore::lookupTransform``; stamp ``None`` is tf2's ``Time(0)``: the latest time every
dynamic edge of the chain covers. A stamp outside an edge's history is an error, never an
extrapolation, beyond ``tolerance``.

The robot and its sensors move in the plane; a transform is x, y, z and yaw (roll and pitch are
dropped by the conversion, which says so). On an apt Jazzy install the real tf2_ros does the
same job for the launch file's consumers.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

from mntf_common.errors import TransformError


@dataclass(frozen=True)
class Planar:
    """A rigid transform in the plane plus a height: the child frame's pose in its parent."""

    x: float = 0.0  # [m]
    y: float = 0.0  # [m]
    z: float = 0.0  # [m]
    yaw: float = 0.0  # [rad]

    def compose(self, other: Planar) -> Planar:
        """``self * other``: ``other`` expressed in ``self``'s parent."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Planar(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            self.z + other.z,
            _wrap(self.yaw + other.yaw),
        )

    def inverse(self) -> Planar:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Planar(-(c * self.x + s * self.y), s * self.x - c * self.y, -self.z, _wrap(-self.yaw))

    def apply(self, x: float, y: float) -> tuple[float, float]:
        """A point of the child frame in the parent frame [m]."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.x + c * x - s * y, self.y + s * x + c * y


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _lerp(a: Planar, b: Planar, f: float) -> Planar:
    return Planar(
        a.x + f * (b.x - a.x),
        a.y + f * (b.y - a.y),
        a.z + f * (b.z - a.z),
        _wrap(a.yaw + f * _wrap(b.yaw - a.yaw)),
    )


class _Edge:
    def __init__(self, parent: str, static: bool) -> None:
        self.parent = parent
        self.static = static
        self.stamps: deque[float] = deque()
        self.values: deque[Planar] = deque()

    def add(self, stamp: float, value: Planar, keep: float) -> None:
        if self.static:
            self.stamps, self.values = deque([stamp]), deque([value])
            return
        if self.stamps and stamp < self.stamps[-1]:
            # Out of order (two publishers, DDS reordering): insert in place.
            i = bisect.bisect_left(self.stamps, stamp)
            if i < len(self.stamps) and self.stamps[i] == stamp:
                self.values[i] = value
                return
            self.stamps.insert(i, stamp)
            self.values.insert(i, value)
        elif self.stamps and stamp == self.stamps[-1]:
            self.values[-1] = value
        else:
            self.stamps.append(stamp)
            self.values.append(value)
        while self.stamps and self.stamps[-1] - self.stamps[0] > keep:
            self.stamps.popleft()
            self.values.popleft()

    def at(self, stamp: float, tolerance: float, child: str) -> Planar:
        if self.static:
            return self.values[0]
        first, last = self.stamps[0], self.stamps[-1]
        if stamp <= first:
            if first - stamp > tolerance:
                raise TransformError(
                    f"{self.parent} -> {child}: no transform at {stamp:.3f} s (history starts {first:.3f} s)"
                )
            return self.values[0]
        if stamp >= last:
            if stamp - last > tolerance:
                raise TransformError(
                    f"{self.parent} -> {child}: no transform at {stamp:.3f} s, the latest is {stamp - last:.3f} s older"
                )
            return self.values[-1]
        i = bisect.bisect_right(self.stamps, stamp)
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        return _lerp(self.values[i - 1], self.values[i], (stamp - t0) / (t1 - t0))


class TransformBuffer:
    """The tree's edges with ``cache_time`` seconds of history each."""

    def __init__(self, cache_time: float = 10.0, tolerance: float = 0.05) -> None:
        self.cache_time = cache_time  # [s] history kept per dynamic edge
        self.tolerance = tolerance  # [s] how far past an edge's history a lookup may reach
        self._edges: dict[str, _Edge] = {}  # child -> edge to its parent

    def set_transform(self, parent: str, child: str, stamp: float, value: Planar, static: bool = False) -> None:
        """Record one transform (a child has one parent, as in tf; a new parent replaces it)."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        if not parent or not child or parent == child:
            raise TransformError(f"transform '{parent}' -> '{child}' names no frame or the same frame twice")
        if not all(math.isfinite(v) for v in (stamp, value.x, value.y, value.z, value.yaw)):
            raise TransformError(f"transform {parent} -> {child} has non-finite values")
        if self._reaches(parent, child):
            raise TransformError(f"transform {parent} -> {child} would close a loop in the tree")
        edge = self._edges.get(child)
        if edge is None or edge.parent != parent or edge.static != static:
            edge = self._edges[child] = _Edge(parent, static)
        edge.add(stamp, value, self.cache_time)

    def _reaches(self, frame: str, ancestor: str) -> bool:
        seen = 0
        while frame in self._edges and seen <= len(self._edges):
            frame = self._edges[frame].parent
            if frame == ancestor:
                return True
            seen += 1
        return False

    def frames(self) -> set[str]:
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        out = [frame]
        while out[-1] in self._edges and len(out) <= len(self._edges) + 1:
            out.append(self._edges[out[-1]].parent)
        return out

    def lookup(self, target: str, source: str, stamp: float | None = None) -> Planar:
        """The pose of ``source`` in ``target`` at ``stamp`` [s] (None: the latest common time).

        Raises TransformError naming the missing or stale edge."""
        target, source = target.lstrip("/"), source.lstrip("/")
        if target == source:
            return Planar()
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            known = ", ".join(sorted(self.frames())) or "none"
            raise TransformError(f"no transform from '{source}' to '{target}' (frames known: {known})")
        path_s, path_t = up_s[: up_s.index(common)], up_t[: up_t.index(common)]
        edges = [self._edges[f] for f in path_s + path_t]
        if stamp is None:
            dynamic = [e.stamps[-1] for e in edges if not e.static]
            stamp = min(dynamic) if dynamic else 0.0
        in_common_s = Planar()
        for f in path_s:  # source -> common: compose parent-first
            in_common_s = self._edges[f].at(stamp, self.tolerance, f).compose(in_common_s)
        in_common_t = Planar()
        for f in path_t:
            in_common_t = self._edges[f].at(stamp, self.tolerance, f).compose(in_common_t)
        return in_common_t.inverse().compose(in_common_s)

    def latest_stamp(self, target: str, source: str) -> float | None:
        """The latest time a lookup between the two frames covers (None: no chain or static only)."""
        target, source = target.lstrip("/"), source.lstrip("/")
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            return None
        fr = up_s[: up_s.index(common)] + up_t[: up_t.index(common)]
        dynamic = [self._edges[f].stamps[-1] for f in fr if not self._edges[f].static]
        return min(dynamic) if dynamic else None
