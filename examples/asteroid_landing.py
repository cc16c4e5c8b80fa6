"""The paper's Bennu landing on the package's default body (or a shape model given by path).

Run:  python examples/asteroid_landing.py [--shape PATH.obj] [OUT]

What it should show: with perfect observations the lander touches down within a few metres of the
landing site without touching the obstacle; with a constant 4 m error on z the nominal controller
hits the obstacle, while the robust controller (Δ = 8 m) flies over it and lands.

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 flies 4 cycles instead of 120 (no landing yet).
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

from robust_myopic.plotting import plot_landing
from robust_myopic.studies.scenarios import AsteroidConfig, build_scene, run_asteroid

SMOKE = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"


def main(out: Path, shape: str | None) -> None:
    cfg = AsteroidConfig() if shape is None else replace(AsteroidConfig(), shape_path=shape)
    if SMOKE:
        cfg = replace(cfg, cycles=4)
    scene = build_scene(cfg)
    runs = [
        run_asteroid(cfg, scene=scene, controller="nominal", formulation="box-socp"),
        run_asteroid(cfg, scene=scene, controller="nominal", error=4.0, formulation="box-socp"),
        run_asteroid(cfg, scene=scene, controller="robust", error=4.0, delta=8.0,
                     formulation="box-socp"),
    ]
    print(f"body: {scene.body}")
    for rec in runs:
        s = rec.summary()
        landing = "-" if s["landing_error"] is None else f"{s['landing_error']:.2f} m"
        print(f"{s['controller']:8s} e={s['error']:.0f} m  status={s['status']:9s} "
              f"min_clearance={s['min_clearance']:+.2f} m  landing_error={landing}")
    plot_landing(runs, scene.shape.vertices, scene.shape.faces, out / "asteroid_example.png",
                 scene.body)
    print(f"figure in {out}")


if __name__ == "__main__":
    args = sys.argv[1:]
    shape = None
    if "--shape" in args:
        i = args.index("--shape")
        shape = args[i + 1]
        del args[i : i + 2]
    main(Path(args[0]) if args else Path("results"), shape)
