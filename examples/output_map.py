"""Steer an output of the state: a unicycle's look-ahead point through an ``OutputMap``.

Run:  python examples/output_map.py

The plant is a unicycle written as the user has it: its state is the *axle* ``(x, y, θ)``
and its inputs the forward speed ``v`` and the turn rate ``ω``. No input moves the axle
sideways, so steering ``(x, y)`` itself fails (the controller warns that ``ω`` moves nothing).
The standard remedy is to steer the point ``L`` ahead of the axle,
``h(x) = (x + L cos θ, y + L sin θ)``. The controller is given that map, its Jacobian and a
bound on its second derivatives (``|∂²h_i/∂θ²| <= L``, zero elsewhere) as
``OutputMap(h, J, n_states=3, n_outputs=2, curvature=C)``; each cycle it maps the observed
axle states, learns the point's motion and decides on it. The sensor reads the axle with
±0.03 m (iid uniform) and the heading with ±0.005 rad; the robust controller's set is
``Box([0.03, 0.03, 0.005])`` about the *states*, which the map turns into the certified set of
the *outputs* (the Jacobian's image plus the Taylor remainder ``L (0.005)² / 2``). An output
map goes without the set memory, so the noise is kept small against the probes' motion.

What it should show: one line per run — nominal and robust — with the collision verdict of the
steered point (the simulator judges ``h`` of the true state), the final distance of the point
to the goal and whether the realised output errors stayed in every cycle's certified set
(``errors_in_set``); both reach the goal past the disk, the robust run without collision
and with its errors inside in every cycle (30 / 30). ``OutputMap.check_jacobian`` runs
first and prints the largest difference between the Jacobian and central differences of ``h``.

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 runs 12 cycles instead of 30.
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from robust_myopic import (
    Ball,
    Box,
    FirstOrderPredictor,
    Goodness,
    InputBox,
    MyopicController,
    ObstacleRepulsion,
    OutputMap,
    ProbeDesign,
    TargetDistance,
    UniformNoise,
    run_closed_loop,
)
from robust_myopic.sim.plant import ControlAffineSystem

SMOKE = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"
CYCLES = 12 if SMOKE else 30
L = 2.0                                   # look-ahead of the steered point (m)
GOAL, DISK = np.array([16.0, 0.0]), Ball([8.0, 0.3], 2.0)
NOISE = [0.03, 0.03, 0.005]               # axle position (m), heading (rad)

# --- the user's plant (only the simulator sees it): the axle of a unicycle ------------------
unicycle = ControlAffineSystem(
    lambda x: np.zeros(3),
    lambda x: np.array([[np.cos(x[2]), 0.0], [np.sin(x[2]), 0.0], [0.0, 1.0]]),
    n_states=3, n_inputs=2)

# --- the output the controller steers: the point L ahead, with its derivatives --------------
curvature = np.zeros((2, 3, 3))
curvature[:, 2, 2] = L                    # |∂²(L cos θ)/∂θ²|, |∂²(L sin θ)/∂θ²| <= L
ahead = OutputMap(
    lambda x: np.array([x[0] + L * np.cos(x[2]), x[1] + L * np.sin(x[2])]),
    lambda x: np.array([[1.0, 0.0, -L * np.sin(x[2])], [0.0, 1.0, L * np.cos(x[2])]]),
    n_states=3, n_outputs=2, curvature=curvature, name="look-ahead point")


def controller(robust: bool) -> MyopicController:
    """The nominal or robust controller of the look-ahead point."""
    goodness = Goodness([TargetDistance(GOAL), ObstacleRepulsion(DISK.center, 2.0)],
                        horizon=4.0, obstacle=DISK, constraint="point", path_check=True,
                        margin=0.05)
    return MyopicController(
        goodness, InputBox([-0.5, -0.3], [1.5, 0.3]),
        ProbeDesign(ProbeDesign.simplex(2, 1.0).offsets * [0.5, 0.1]), eps=1.0,
        predictor=FirstOrderPredictor([0, 1]), formulation="box-socp",
        uncertainty=Box(NOISE) if robust else None, output_map=ahead, initial_u=[0.0, 0.0])


def main() -> None:
    """Check the Jacobian, then run nominal and robust; print one line each."""
    print(f"jacobian check: max |J - central differences| = "
          f"{ahead.check_jacobian([1.0, -2.0, 0.7]):.2e}")
    for robust in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the nominal run is warned its set is {0}
            rec = run_closed_loop(unicycle, controller(robust), [0.0, 0.0, 0.0], CYCLES,
                                  position_index=[0, 1], target=GOAL, obstacle=DISK,
                                  observation=UniformNoise(NOISE, seed=3), fine_steps=8)
        inside = sum(bool(c.errors_in_set) for c in rec.cycles)
        name = "robust" if robust else "nominal"
        print(f"{name:8s} collided={rec.collided} min_clearance={rec.min_clearance:.2f} "
              f"final_distance={rec.final_distance:.2f} "
              f"errors_in_set={inside}/{len(rec.cycles)}")


if __name__ == "__main__":
    main()
