"""Example 1 of the paper: a double integrator passing a half-disk obstacle.

Run:  python examples/example1.py [OUT]

What it should show: with perfect observations the nominal controller reaches the origin
(final distance < 1 m) without entering the obstacle; with a constant error e = 1.5 m on x2 the
nominal controller collides (it believes it is higher than it is), while the robust controller
with Δ = 1.5 e avoids the obstacle and ends within e + 1 m of the target.

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 runs 9 cycles instead of 40 (just past the obstacle).
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

from robust_myopic.plotting import plot_comparison, plot_plane
from robust_myopic.studies.scenarios import Example1Config, run_example1

SMOKE = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"


def main(out: Path) -> None:
    cfg = replace(Example1Config(), cycles=9) if SMOKE else Example1Config()
    perfect = run_example1(cfg, controller="nominal")
    nominal = run_example1(cfg, controller="nominal", error=1.5)
    robust = run_example1(cfg, controller="robust", error=1.5, delta=2.25)
    for rec in (perfect, nominal, robust):
        s = rec.summary()
        print(f"{s['controller']:8s} e={s['error']:.1f}  collided={s['collided']!s:5s}  "
              f"min_clearance={s['min_clearance']:+.3f} m  "
              f"final_distance={s['final_distance']:.3f} m  "
              f"median decision {s['solve_time_median_s'] * 1e3:.0f} ms")
    plot_plane([perfect], out / "example1_s1.png", "perfect observations")
    plot_comparison([nominal], [robust], out / "example1_s2.png")
    print(f"figures in {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results"))
