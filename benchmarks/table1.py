#!/usr/bin/env python3
"""The paper's Table I on map_server worlds: ``mntf explore`` on each, one table of the results.

Runs ``mntf explore WORLD --out OUT/NAME`` for every world in turn (never two at once: they
share the cores), then reads each ``OUT/NAME/metrics.json`` and prints one Markdown table:
coverage of the reachable free area, collisions, planning success on the random pairs (any
valid answer, and neural only: no segment fell back to FMM), the single-network comparison's
success on the same pairs, training time per map frame (FT), mapping time (MT, simulated and
wall) and distance. Arguments after ``--`` go to every ``mntf explore``.

``--replan`` explores nothing: it plans the same random pairs again with the current planner
on each run's saved bundle (the networks as that run trained them) and prints the planning
columns next to the ones the run recorded, to measure a planner change without exploring again.

    python benchmarks/table1.py --out /tmp/table1 [WORLD.yaml ...] [--collect | --replan] [-- --time-limit 2400]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

DEFAULT = ["ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d", "kth_50052751"]


def row(m: dict) -> str:  # type: ignore[type-arg]
    single = m.get("single_network", {})
    return (
        f"| {m['world']} | {m['reachable_free_area_m2']:.0f} | {'yes' if m['finished'] else 'no'} "
        f"| {100 * m['coverage']:.1f} % | {m['collisions']} | {m['rooms_confirmed']}/{m['rooms_found']} "
        f"| {m['subnetworks_trained']}/{m['subnetworks']} | {100 * m['success_rate']:.1f} % "
        f"| {100 * m['neural_success_rate']:.1f} % | {100 * single.get('success_rate', float('nan')):.1f} % "
        f"| {m['frame_train_s_mean']:.3f} | {m['mapping_time_s']:.0f} / {m['mapping_wall_s']:.0f} "
        f"| {m['distance_m']:.0f} |"
    )


HEADER = (
    "| world | reachable free [m^2] | finished | coverage | collisions | rooms confirmed | nets trained "
    "| success (any) | success (neural) | single network | FT [s] | MT sim / wall [s] | distance [m] |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)


def main() -> int:
    argv = sys.argv[1:]
    extra: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1 :]
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="*", help="map_server world YAMLs (default: the four shared worlds)")
    ap.add_argument("--out", required=True, help="one folder per world under this")
    ap.add_argument("--collect", action="store_true", help="only read the existing results")
    ap.add_argument("--replan", action="store_true", help="plan the pairs again on the saved bundles")
    args = ap.parse_args(argv)
    worlds = args.worlds or [
        str(Path(__file__).resolve().parents[2] / "shared" / "worlds" / f"{n}.yaml") for n in DEFAULT
    ]
    out = Path(args.out)
    if args.replan:
        return replan(out, worlds)
    rows = []
    for w in worlds:
        d = out / Path(w).stem
        if not args.collect:
            cmd = ["mntf", "explore", w, "--out", str(d), "--quiet", *extra]
            print("$", " ".join(cmd), flush=True)
            rc = subprocess.call(cmd)
            if rc:
                print(f"[table1] {Path(w).stem}: mntf explore exited with {rc}", flush=True)
        f = d / "metrics.json"
        if f.exists():
            rows.append(row(json.loads(f.read_text())))
        else:
            print(f"[table1] {Path(w).stem}: no metrics.json", flush=True)
    table = HEADER + "\n" + "\n".join(rows)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table1.md").write_text(table + "\n")
    return 0


def replan(out: Path, worlds: list[str]) -> int:
    from mntf_eval.core.table1 import modular_success

    lines = [
        "| world | pairs | success (any), run | success (any), now | success (neural), run | success (neural), now |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for w in worlds:
        d = out / Path(w).stem
        f = d / "metrics.json"
        if not f.exists() or not (d / "bundle").exists():
            print(f"[table1] {Path(w).stem}: no metrics.json or bundle in {d}", flush=True)
            continue
        m = json.loads(f.read_text())
        now = modular_success(d / "bundle", int(m["pairs"]), int(m.get("seed", 0)))
        lines.append(
            f"| {m['world']} | {now['pairs']} | {100 * m['success_rate']:.1f} % | {100 * now['success_rate']:.1f} % "
            f"| {100 * m['neural_success_rate']:.1f} % | {100 * now['neural_success_rate']:.1f} % |"
        )
    table = "\n".join(lines)
    print(table)
    (out / "replan.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
