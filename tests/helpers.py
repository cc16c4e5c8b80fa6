"""Helpers shared by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robust_myopic.sim.plant import ControlAffineSystem

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
BENNU = SHARED / "data" / "bennu" / "bennu_nolan2013_km.obj"


def collect(plant, x0, probe_inputs, eps):
    """Observations y_0 … y_{m+1} of one probing cycle on ``plant``."""
    x = np.asarray(x0, dtype=float)
    ys = [x.copy()]
    for u in probe_inputs:
        x = plant.propagate(x, u, eps, 8)[-1]
        ys.append(x.copy())
    return np.array(ys)


def constant_system(F, G) -> ControlAffineSystem:
    """x' = F + G u (constant f and g)."""
    F = np.asarray(F, dtype=float)
    G = np.asarray(G, dtype=float)
    return ControlAffineSystem(lambda x: F, lambda x: G, F.size, G.shape[1])


def body_model(name: str):
    """A test body: ``"ellipsoid<k>"`` (k subdivisions) or ``"nolan"`` (skips when absent)."""
    import pytest

    from robust_myopic.sim.plant.shape import ellipsoid_mesh, load_obj

    if name == "nolan":
        if not BENNU.exists():
            pytest.skip("Nolan 2013 Bennu model not present")
        return load_obj(BENNU, "km")
    return ellipsoid_mesh(subdivisions=int(name[-1]))
