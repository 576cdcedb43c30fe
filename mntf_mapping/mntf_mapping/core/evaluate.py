"""Scoring a built map against the world it was built in (tests, benchmarks, exploration runs)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mntf_common.core.grid import GridMap


@dataclass(frozen=True)
class MapScore:
    agreement: float  # [1] observed cells whose free / occupied call matches the world
    observed: int  # [cells] cells the map calls free or occupied
    broken_walls: int  # [cells] world obstacle cells the map calls free


def score_map(mapped: GridMap, world: GridMap) -> MapScore:
    """Compare observed cells; the world's unknown (and outside) counts as wall."""
    r0 = int(round((mapped.origin_y - world.origin_y) / world.resolution))
    c0 = int(round((mapped.origin_x - world.origin_x) / world.resolution))
    rr, cc = np.nonzero(mapped.data >= 0)
    wr, wc = rr + r0, cc + c0
    inside = (wr >= 0) & (wr < world.rows) & (wc >= 0) & (wc < world.cols)
    truth = np.full(len(rr), 100, np.int16)
    truth[inside] = world.data[wr[inside], wc[inside]]
    mine = mapped.data[rr, cc]
    ok = ((mine == 0) & (truth == 0)) | ((mine == 100) & (truth != 0))
    return MapScore(
        float(ok.mean()) if len(ok) else float("nan"), int(len(rr)), int(((mine == 0) & (truth >= 50)).sum())
    )
