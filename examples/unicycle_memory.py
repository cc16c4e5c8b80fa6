"""The unicycle reach-avoid scene, with and without memory, under GPS-like position noise.

Run:  python examples/unicycle_memory.py [E] [OUT]

A unicycle steered by a point 12 m ahead of its axle drives from (0, 0) to (40, 0) past a disk
of radius 4 m at (20, 1); its position is observed with iid uniform noise of ±E m per component
(default 0.6), its heading to ±0.01 rad. The robust controller (``box-socp``, a ``Box`` of
Δ = E) runs twice: with its set carried across cycles and its model identified over the last 16
cycles (the scene's default), and with one-cycle learning (the paper's). The perfect-observation
run is the reference for the arrival time.

What it should show: one line per run (controller, memory, whether it collided, the least
clearance of the steered point and of the axle, the final distance, the cycles until the true
point came within E + 0.5 m of the goal and that number over the reference's). Both robust runs
keep clear of the disk (positive clearances) and their truth inside every certified set (audit
1.000); with memory the robot reaches the goal, without it the learned velocity is uncertain
by 2E/ε and it creeps. The records are written to OUT/runs.

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 runs 8 cycles instead of 50 (before the disk).
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

from robust_myopic.studies.scenarios.unicycle import (
    UnicycleConfig,
    arrival_cycles,
    axle_clearance,
    run_unicycle,
)

SMOKE = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"


def main(error: float, out: Path) -> None:
    cfg = replace(UnicycleConfig(), cycles=8 if SMOKE else 50)
    radius = error + 0.5
    reference = run_unicycle(cfg, controller="robust", delta=0.0)
    ref = arrival_cycles(reference, radius, cfg.cycle_duration)
    print(f"unicycle reach-avoid, e = {error:g} m, {cfg.cycles} cycles of "
          f"{cfg.cycle_duration:g} s; perfect observations arrive within {radius:g} m after "
          f"{'-' if ref is None else f'{ref:.1f}'} cycles")
    for memory in (True, False):
        rec = run_unicycle(cfg, controller="robust", error=error, delta=error, seed=0,
                           memory=memory, model_window=None if memory else 1)
        s = rec.summary()
        arrived = arrival_cycles(rec, radius, cfg.cycle_duration)
        ratio = "-" if arrived is None or not ref else f"{arrived / ref:.2f}"
        label = "on " if memory else "off"
        collided = "yes" if s["collided"] else "no"
        print(f"robust memory={label} collided={collided} clearance={s['min_clearance']:.2f} m "
              f"axle_clearance={axle_clearance(rec, cfg):.2f} m "
              f"final_distance={s['final_distance']:.2f} m "
              f"arrival={'-' if arrived is None else f'{arrived:.1f}'} ratio={ratio} "
              f"audit={s['audit_inside_fraction']:.3f}")
        rec.save(out / "runs", f"unicycle_e{error:g}_{'memory' if memory else 'memoryless'}")
    print(f"records in {out / 'runs'}")


if __name__ == "__main__":
    args = sys.argv[1:]
    e = float(args[0]) if args else 0.6
    main(e, Path(args[1]) if len(args) > 1 else Path("results"))
