"""Run OMPL's RRTConnect or LazyPRM on benchmark pairs, in a child process of the Table II runner.

Isolated in its own process because the ompl 1.7.0 wheel aborts the interpreter at exit
("double free or corruption"); the parent reads the result file, written atomically before
the exit. Usage: ``python -m mntf_eval.ompl_worker IN.npz OUT.json``.

State validity: the state's cell is safe for the robot (the benchmark's ClearanceMap);
motions are checked every quarter cell. Solutions are simplified by OMPL's path simplifier
(time counted), then validated by the benchmark's own checker in the parent.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any

import numpy as np
import numpy.typing as npt


def main(argv: list[str]) -> int:
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    inp = np.load(argv[0])
    safe = inp["safe"].astype(bool)
    res = float(inp["resolution"])
    ox, oy = (float(v) for v in inp["origin"])
    pairs = inp["pairs"]
    planner_name = str(inp["planner"])
    timeout = float(inp["timeout"])
    seed = int(inp["seed"])
    warmup = inp["warmup"]
    rows, cols = safe.shape
    ou.RNG.setSeed(seed + 1)
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, ox)
    bounds.setHigh(0, ox + cols * res)
    bounds.setLow(1, oy)
    bounds.setHigh(1, oy + rows * res)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)

    def valid(state: Any) -> bool:
        c = int((state[0] - ox) / res)
        r = int((state[1] - oy) / res)
        return 0 <= r < rows and 0 <= c < cols and bool(safe[r, c])

    ss.setStateValidityChecker(ob.StateValidityCheckerFn(valid))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.25 * res / space.getMaximumExtent())
    planner = og.RRTConnect(si) if planner_name == "rrtconnect" else og.LazyPRM(si)
    ss.setPlanner(planner)
    ss.setup()

    def solve(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> tuple[bool, float, list[list[float]]]:
        s, g = ob.State(space), ob.State(space)
        s()[0], s()[1] = float(a[0]), float(a[1])
        g()[0], g()[1] = float(b[0]), float(b[1])
        if planner_name == "lazyprm":
            planner.clearQuery()  # keep the roadmap between queries
        else:
            ss.clear()
        ss.setStartAndGoalStates(s, g)
        t0 = time.perf_counter()
        status = ss.solve(timeout)
        ok = bool(status) and ss.haveExactSolutionPath()
        pts: list[list[float]] = []
        if ok:
            ss.simplifySolution(max(timeout - (time.perf_counter() - t0), 0.01))
            path = ss.getSolutionPath()
            pts = [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
        return ok, time.perf_counter() - t0, pts

    build = 0.0
    for a, b in warmup:  # LazyPRM: grows the roadmap the timed queries then reuse
        build += solve(a, b)[1]
    results = []
    for a, b in pairs:
        ok, dt, pts = solve(a, b)
        results.append({"ok": ok, "time_s": dt, "path": pts})
    out = {"planner": planner_name, "roadmap_build_s": build, "results": results}
    tmp = argv[1] + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(out, f)
    os.replace(tmp, argv[1])
    sys.stdout.flush()
    os._exit(0)  # skip the wheel's crashing interpreter teardown (see the module docstring)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
