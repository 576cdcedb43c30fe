#!/usr/bin/env python3
"""The paper's Table I on map_server worlds: SR / FT / MT for three systems, one table.

For every world (never two runs at once: they share the cores) and every system of
``--systems`` it runs ``mntf explore WORLD --out OUT/NAME/SYSTEM --system SYSTEM``:

- ``modular`` (ours): one network per subnetwork, trained online, driving the explorer;
- ``antfields``: one network over the whole growing map, trained online during its own
  exploration and used for its views and backtracking (the segmenter's ``single_room``);
- ``tdm`` is no run of its own: one network trained offline on the modular run's final map for
  as long as all modular networks together (``mntf explore``'s single-network comparison).

Columns: SR strictly neural (a pair counts only when every segment is a network rollout that
passed the clearance check; what joins rollouts to entry points are anchors and their straight
or grid stubs), SR lenient (any valid answer), FT (training time per incoming map frame while
exploring), MT (time until exploration finished and every network converged, simulated and
wall clock; TDM: the modular exploration's time plus its offline training, which has no
simulated clock, so only the wall figure compares on one clock), coverage of the reachable free
area, collisions, distance, backtracks. Arguments after ``--`` go to every ``mntf explore``.

``--replan`` explores nothing: it plans the same random pairs again with the current planner
on each modular run's saved bundle and prints the planning columns next to the ones the run
recorded, to measure a planner change without exploring again.

    python benchmarks/table1.py --out /tmp/table1 [WORLD.yaml ...] [--systems modular antfields]
        [--collect | --replan] [-- --time-limit 2400]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

DEFAULT = ["ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d", "kth_50052751"]


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.1f} %"


def _num(v: float | None, fmt: str = ".0f") -> str:
    return "-" if v is None else format(v, fmt)


def rows(m: dict[str, Any]) -> list[str]:
    """The run's row, and for a modular run the TDM row from its offline comparison."""
    name = {"modular": "mNTFields (ours)", "antfields": "ANTFields-style"}[m.get("system", "modular")]
    out = [
        f"| {m['world']} | {name} | {_pct(m['neural_success_rate'])} | {_pct(m['success_rate'])} "
        f"| {_num(m.get('ft_s'), '.3f')} | {_num(m.get('mt_s'))} | {_num(m.get('mt_wall_s'))} | {_pct(m['coverage'])} "
        f"| {m['collisions']} | {m['distance_m']:.0f} | {m.get('backtracks', '-')} "
        f"| {m['subnetworks_trained']}/{m['subnetworks']} |"
    ]
    single = m.get("single_network")
    if single:
        from mntf_eval.core.table1 import tdm_mt

        mt, mt_wall = tdm_mt(m)
        out.append(
            f"| {m['world']} | TDM-style (offline) | {_pct(single['success_rate'])} | - | - (offline, "
            f"{single['train_s']:.0f} s) | {mt:.0f} | {mt_wall:.0f} | (modular's) | - | - | - | 1/1 |"
        )
    return out


HEADER = (
    "| world | system | SR neural | SR any | FT [s] | MT [s sim] | MT [s wall] | coverage | collisions "
    "| distance [m] | backtracks | nets converged |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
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
    ap.add_argument(
        "--systems", nargs="+", default=["modular", "antfields"], choices=["modular", "antfields"], help="systems run"
    )
    args = ap.parse_args(argv)
    worlds = args.worlds or [
        str(Path(__file__).resolve().parents[2] / "shared" / "worlds" / f"{n}.yaml") for n in DEFAULT
    ]
    out = Path(args.out)
    if args.replan:
        return replan(out, worlds)
    lines: list[str] = []
    for w in worlds:
        for system in args.systems:
            d = out / Path(w).stem / system
            if not args.collect:
                cmd = ["mntf", "explore", w, "--out", str(d), "--system", system, "--quiet", *extra]
                print("$", " ".join(cmd), flush=True)
                rc = subprocess.call(cmd)
                if rc:
                    print(f"[table1] {Path(w).stem} {system}: mntf explore exited with {rc}", flush=True)
            f = d / "metrics.json"
            if f.exists():
                lines += rows(json.loads(f.read_text()))
            else:
                print(f"[table1] {Path(w).stem} {system}: no metrics.json", flush=True)
    table = HEADER + "\n" + "\n".join(lines)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table1.md").write_text(table + "\n")
    return 0


def replan(out: Path, worlds: list[str]) -> int:
    from mntf_eval.core.table1 import modular_success, not_neural_summary

    lines = [
        "| world | pairs | success (any), run | success (any), now | success (neural), run | success (neural), now |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    notes: list[str] = []
    for w in worlds:
        d = out / Path(w).stem / "modular"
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
        why = not_neural_summary(now)
        if why:
            notes.append(f"{m['world']}: {why}")
    table = "\n".join(lines + [""] + notes)
    print(table)
    (out / "replan.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
