"""Figures of the evaluation (matplotlib, Agg, axes in metres) and the report's HTML.

The demo's report: the map with rooms coloured, entry points and graph edges with their
weights; each subnetwork's travel-time contour lines from one of its entry points (as the
paper's Fig. 1); planner paths beside FMM's on the same pairs; exploration over time (coverage
and rooms confirmed against time) and the robot's trajectory. Table II: example pairs with
every planner's path.
"""

from __future__ import annotations

import html
import math
import re
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_planner.core.bundle import BundleContent
from mntf_planner.core.planner import Planner

Polyline = npt.NDArray[np.float64]  # (n, 2) [m]


def _plt() -> ModuleType:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _bounds(grid: GridMap, margin: float = 1.0) -> tuple[float, float, float, float]:
    """[m] x0, x1, y0, y1 of the mapped (known) cells plus ``margin``: a live map's grid grows
    in blocks and is mostly unknown at its edges."""
    rr, cc = np.nonzero(grid.data >= 0)
    if len(rr) == 0:
        return grid.origin_x, grid.origin_x + grid.width_m, grid.origin_y, grid.origin_y + grid.height_m
    res = grid.resolution
    return (
        grid.origin_x + cc.min() * res - margin,
        grid.origin_x + (cc.max() + 1) * res + margin,
        grid.origin_y + rr.min() * res - margin,
        grid.origin_y + (rr.max() + 1) * res + margin,
    )


def _base(ax: Any, grid: GridMap) -> None:
    img = np.where(grid.data >= 50, 0.0, np.where(grid.data < 0, 0.75, 1.0))
    ext = [grid.origin_x, grid.origin_x + grid.width_m, grid.origin_y, grid.origin_y + grid.height_m]
    ax.imshow(img, cmap="gray", origin="lower", extent=ext, vmin=0, vmax=1, interpolation="nearest")
    x0, x1, y0, y1 = _bounds(grid)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")


def _figsize(grid: GridMap, width: float = 10.0) -> tuple[float, float]:
    x0, x1, y0, y1 = _bounds(grid)
    return width, max(3.0, width * (y1 - y0) / max(x1 - x0, 1e-6) + 0.6)


def rooms_figure(path: Path, bundle: BundleContent) -> None:
    plt = _plt()
    grid, labels = bundle.grid, bundle.labels
    fig, ax = plt.subplots(figsize=_figsize(grid))
    _base(ax, grid)
    ids = sorted(int(v) for v in np.unique(labels) if v)
    rng = np.random.default_rng(3)
    colours = {rid: rng.uniform(0.25, 0.95, 3) for rid in ids}
    rgba = np.zeros(labels.shape + (4,))
    for rid in ids:
        rgba[labels == rid, :3] = colours[rid]
        rgba[labels == rid, 3] = 0.45
    ext = [grid.origin_x, grid.origin_x + grid.width_m, grid.origin_y, grid.origin_y + grid.height_m]
    ax.imshow(rgba, origin="lower", extent=ext, interpolation="nearest")
    for rid in ids:
        r, c = np.nonzero(labels == rid)
        x, y = grid.cell_to_world(int(np.median(r)), int(np.median(c)))
        net = bundle.room_subnet.get(rid, -1)
        ax.text(x, y, f"R{rid}\nnet {net}", fontsize=7, ha="center", va="center")
    pos = {d.id: (d.x, d.y) for d in bundle.doors}
    for e in bundle.edges:
        if e["a"] in pos and e["b"] in pos:
            (x0, y0), (x1, y1) = pos[e["a"]], pos[e["b"]]
            ax.plot([x0, x1], [y0, y1], color="tab:blue" if e.get("predicted") else "tab:gray", lw=0.8, alpha=0.7)
            if math.hypot(x1 - x0, y1 - y0) >= 1.0:  # shorter edges: their labels would overlap
                ax.text(
                    (x0 + x1) / 2,
                    (y0 + y1) / 2,
                    f"{e['travel_time']:.1f} s",
                    fontsize=7,
                    color="navy",
                    ha="center",
                    va="center",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
                )
    if pos:
        xy = np.array(list(pos.values()))
        ax.scatter(xy[:, 0], xy[:, 1], s=18, c="red", zorder=5, label="entry points")
    ax.plot([], [], color="tab:blue", label="edge, predicted by the room's network [s]")
    ax.plot([], [], color="tab:gray", label="edge, grid estimate [s]")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(f"{len(ids)} rooms, {len(bundle.doors)} entry points, {len(bundle.edges)} edges")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fields_figure(path: Path, bundle: BundleContent, planner: Planner) -> int:
    """Contours of each trained subnetwork's arrival time from one of its entry points."""
    plt = _plt()
    rm = planner.roadmap
    grid, labels = bundle.grid, bundle.labels
    fig, ax = plt.subplots(figsize=_figsize(grid))
    _base(ax, grid)
    drawn = 0
    fields: list[tuple[Any, Any, Any, Any]] = []  # xs, ys, t, source: drawn on one colour scale
    if rm is not None and rm.bank is not None:
        for nid, k in sorted(rm.bank_index.items()):
            rooms = [r for r, n in bundle.room_subnet.items() if n == nid]
            mask = np.isin(labels, rooms) & rm.cmap.safe
            if mask.sum() < 20:
                continue
            rr, cc = np.nonzero(mask)
            doors = [d for d in rm.layout.doors if set(d.rooms) & set(rooms)]
            if doors:
                src = np.array([doors[0].x, doors[0].y])
            else:
                src = np.array(grid.cell_to_world(int(np.median(rr)), int(np.median(cc))))
            step = max(1, int(round(0.1 / grid.resolution)))
            r0, r1, c0, c1 = rr.min(), rr.max() + 1, cc.min(), cc.max() + 1
            gr, gc = np.mgrid[r0:r1:step, c0:c1:step]
            xs, ys = grid.cell_to_world(gr, gc)
            pts = np.column_stack([xs.ravel(), ys.ravel()])
            t = rm.bank.predict_time(np.repeat(src[None], len(pts), axis=0), pts, np.full(len(pts), k))
            t = t.reshape(gr.shape)
            t[~mask[gr, gc]] = np.nan
            if not np.isfinite(t).any():
                continue
            fields.append((xs, ys, t, src))
    if fields:
        top = max(float(np.nanmax(t)) for _, _, t, _ in fields)
        from matplotlib.ticker import MaxNLocator

        levels = MaxNLocator(nbins=12).tick_values(0.0, top)[1:]  # round seconds on the colorbar
        cs = None
        for xs, ys, t, src in fields:
            cs = ax.contour(xs, ys, t, levels=levels, cmap="viridis", vmin=0.0, vmax=top, linewidths=0.8)
            ax.clabel(cs, levels=levels[1::3], fmt="%.0f s", fontsize=6, inline=True)
            ax.scatter([src[0]], [src[1]], marker="*", s=50, c="red", zorder=5)
            drawn += 1
        if cs is not None:
            fig.colorbar(cs, ax=ax, label="arrival time from the red star [s at 1 m/s]", shrink=0.8)
    ax.set_title(f"travel-time contours of {drawn} subnetworks from one entry point each")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return drawn


def routes_figure(path: Path, grid: GridMap, routes: list[dict[str, Any]]) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=_figsize(grid))
    _base(ax, grid)
    cols = plt.get_cmap("tab10")
    for i, r in enumerate(routes):
        col = cols(i % 10)
        for key, name, lw, ls in (("mntf", "mNTFields", 1.8, "-"), ("fmm", "FMM", 1.0, "--")):
            if r.get(f"{key}_path"):
                p = np.array(r[f"{key}_path"])
                label = f"#{i} {name} {r[f'{key}_length_m']:.1f} m, {1e3 * r[f'{key}_time_s']:.1f} ms"
                ax.plot(p[:, 0], p[:, 1], color=col, lw=lw, ls=ls, label=label)
        ax.scatter(*r["start"], c=[col], marker="o", s=25, zorder=5)
        ax.scatter(*r["goal"], c=[col], marker="*", s=60, zorder=5)
    ax.legend(loc="upper right", fontsize=6, ncol=2)
    ax.set_title("example routes: mNTFields (solid, through the plan service) and FMM (dashed)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def exploration_figure(
    path: Path, grid: GridMap, timeline: list[dict[str, float]], trajectory: list[list[float]]
) -> None:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 5.5))
    if timeline:
        t = np.array([e["sim_s"] for e in timeline])
        cov = np.array([e["coverage"] for e in timeline]) * 100
        a1.plot(t, cov, color="tab:blue", label="coverage [%]")
        a1.set_xlabel("simulated time [s]")
        a1.set_ylabel("coverage of the reachable free area [%]")
        a1.set_ylim(0, 105)
        b = a1.twinx()
        b.step(t, [e["rooms_confirmed"] for e in timeline], color="tab:green", where="post", label="rooms confirmed")
        b.step(t, [e["rooms_found"] for e in timeline], color="tab:olive", ls=":", where="post", label="rooms found")
        b.step(
            t, [e["nets_trained"] for e in timeline], color="tab:red", ls="--", where="post", label="networks trained"
        )
        b.set_ylabel("count")
        h1, l1 = a1.get_legend_handles_labels()
        h2, l2 = b.get_legend_handles_labels()
        a1.legend(h1 + h2, l1 + l2, loc="lower right", fontsize=8)
    a1.set_title("exploration over time")
    _base(a2, grid)
    if trajectory:
        tr = np.array(trajectory)
        sc = a2.scatter(tr[:, 1], tr[:, 2], c=tr[:, 0] - tr[0, 0], s=4, cmap="plasma")
        fig.colorbar(sc, ax=a2, label="time [s]")
        a2.scatter([tr[0, 1]], [tr[0, 2]], marker="o", c="k", s=30, label="start")
        a2.legend(loc="upper right", fontsize=8)
    a2.set_title("robot trajectory over the final map")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown_to_html(md: str, title: str) -> str:
    """Enough Markdown for this report: headings, paragraphs, lists, pipe tables, images."""
    out: list[str] = []
    lines = md.splitlines()
    i = 0

    def inline(s: str) -> str:
        s = html.escape(s)
        s = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", s)
        return re.sub(r"`(.+?)`", r"<code>\1</code>", s)

    while i < len(lines):
        ln = lines[i]
        if ln.startswith("#"):
            level = len(ln) - len(ln.lstrip("#"))
            out.append(f"<h{level}>{inline(ln[level:].strip())}</h{level}>")
        elif ln.startswith("!["):
            m = re.match(r"!\[(.*?)\]\((.*?)\)", ln)
            if m:
                out.append(
                    f'<p><img src="{html.escape(m.group(2))}" alt="{html.escape(m.group(1))}" style="max-width:100%"></p>'
                )
        elif ln.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                cells = [c.strip() for c in lines[i].strip("|").split("|")]
                if not all(set(c) <= set("-: ") for c in cells):
                    rows.append(cells)
                i += 1
            out.append("<table border=1 cellspacing=0 cellpadding=4>")
            for k, r in enumerate(rows):
                tag = "th" if k == 0 else "td"
                out.append("<tr>" + "".join(f"<{tag}>{inline(c)}</{tag}>" for c in r) + "</tr>")
            out.append("</table>")
            continue
        elif ln.startswith("- "):
            out.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                out.append(f"<li>{inline(lines[i][2:])}</li>")
                i += 1
            out.append("</ul>")
            continue
        elif ln.strip():
            out.append(f"<p>{inline(ln)}</p>")
        i += 1
    body = "\n".join(out)
    return f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title></head><body style='font-family:sans-serif;max-width:1100px;margin:auto'>{body}</body></html>\n"


def paths_figure(
    path: Path,
    grid: GridMap,
    pairs: npt.NDArray[np.float64],
    paths: dict[str, list[Polyline | None]],
    planners: list[str],
    k: int,
    seed: int,
) -> None:
    """Table II: ``k`` of the pairs (seeded pick) with every planner's path."""
    from mntf_eval.core.table2 import LABELS

    plt = _plt()

    rng = np.random.default_rng(seed + 7)
    pick = rng.choice(len(pairs), size=min(k, len(pairs)), replace=False)
    img = np.where(grid.data >= 50, 0.0, np.where(grid.data < 0, 0.6, 1.0))
    ext = (grid.origin_x, grid.origin_x + grid.width_m, grid.origin_y, grid.origin_y + grid.height_m)
    colours = {
        "mntf": "tab:red",
        "fmm": "tab:blue",
        "astar": "tab:green",
        "rrtconnect": "tab:orange",
        "lazyprm": "tab:purple",
    }
    fig, ax = plt.subplots(figsize=(10, 10 * grid.height_m / max(grid.width_m, 1e-6) + 0.8))
    ax.imshow(img, cmap="gray", origin="lower", extent=ext, vmin=0, vmax=1)
    for name in planners:
        first = True
        for i in pick:
            p = paths[name][i]
            if p is None:
                continue
            ax.plot(
                p[:, 0],
                p[:, 1],
                color=colours[name],
                lw=1.6 if name == "mntf" else 1.0,
                label=LABELS[name] if first else None,
                alpha=0.9,
            )
            first = False
    ax.scatter(pairs[pick, 0, 0], pairs[pick, 0, 1], marker="o", c="k", s=25, label="start", zorder=5)
    ax.scatter(pairs[pick, 1, 0], pairs[pick, 1, 1], marker="*", c="k", s=60, label="goal", zorder=5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{len(pick)} example pairs, every planner")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
