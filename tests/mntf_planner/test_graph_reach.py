"""The navigation graph reaches wherever the robot can drive.

When two safe cells are connected on the grid but their rooms' doorways are not joined in the
graph, every query between them falls back to FMM over the whole map (hundreds of MB of arrays
on a 20,000 m^2 plan). So: within each connected piece of the planner's safe cells, the
doorways lying in it are one component of the graph's edges, on real plans and generated ones.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_world
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from mntf_common.core.grid import GridMap
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.core.world import load_world
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions
from mntf_planner.core.clearance import ClearanceMap
from mntf_sim.core.building import BuildingOptions, generate_building


def _split_pieces(grid: GridMap) -> list[tuple[int, int]]:
    """(safe piece, doorways in it) for every safe piece whose doorways the graph's edges do
    not join into one component."""
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
    index = {d.id: i for i, d in enumerate(rg.doors)}
    a = [index[e.a] for e in rg.edges]
    b = [index[e.b] for e in rg.edges]
    n = len(index)
    _, comp = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
    pieces, _ = ndimage.label(ClearanceMap(grid, ROBOT_RADIUS).safe)
    by_piece: dict[int, set[int]] = {}
    for d in rg.doors:
        r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
        if pieces[r, c]:
            by_piece.setdefault(int(pieces[r, c]), set()).add(int(comp[index[d.id]]))
    return [(p, len(cs)) for p, cs in sorted(by_piece.items()) if len(cs) > 1]


@pytest.mark.parametrize(
    "name", ["ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d", "kth_50052751", "kth_50010535_PLAN1"]
)
def test_graph_joins_every_doorway_the_robot_can_drive_between_on_real_plans(name: str) -> None:
    assert _split_pieces(load_world(shared_world(name)).grid) == []


@pytest.mark.parametrize("seed", [3, 11, 27])
def test_graph_joins_every_doorway_the_robot_can_drive_between_on_generated_buildings(seed: int) -> None:
    b = generate_building(BuildingOptions(rooms=30, seed=seed))
    assert _split_pieces(b.grid) == []
