"""The lander's side information: the spin rate and a gravity-gradient bound of the body model.

``ṙ = v``, ``v̇ = -2ω × v - ω × (ω × r) + ∇U(r) + u``: blocks (position, velocity), drift
``[[0, 1], [ω² + s·Γ, 2ω]]`` — the Coriolis Jacobian's norm ``2ω`` (exact), the centrifugal
Jacobian ``diag(ω², ω², 0)`` plus the gravity gradient bound ``Γ`` of the body model times a
safety factor ``s`` — and gain 0 (the thrust enters with ``[0; I]``). Derivation:
``formulations/model-error.md``.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from ...errors import InvalidParameterError
from ...side_information import COVERS, SideInformation
from ...sim.plant.gravity import PolyhedronGravity
from ...sim.plant.shape import ShapeModel

__all__ = ["body_gradient_bound", "lander_side_information"]

#: Gravity-gradient bounds already sampled, by body model (mesh digest, GM, heights).
_GRADIENT_BOUNDS: dict[tuple[str, float, tuple[float, ...]], float] = {}


def body_gradient_bound(shape: ShapeModel, GM: float,
                        heights: Sequence[float] = (0.5, 2.0, 8.0, 32.0)) -> float:
    """The largest gravity-gradient norm ``‖∇²U‖`` (1/s²) sampled over the flight region of a
    body model: ``shape`` (the controller's map, the mesh it computes ``t_go`` on) with ``GM``
    at constant density, built here as its own polyhedron field, not read from the
    simulator's truth.

    The flight region is every point at least ``heights[0]`` (the path margin) above the
    surface. The gradient's entries are harmonic outside the body and vanish far away, so its
    norm (subharmonic) peaks on the region's inner boundary: the samples are the face
    centroids lifted by each of ``heights`` along their normals
    (:meth:`~robust_myopic.sim.plant.gravity.PolyhedronGravity.hessian`, exact at each
    sample). Sampled, not proven between samples: the scenario multiplies it by a safety
    factor, and the audit checks the result against the truth. Cached per body model.
    """
    digest = hashlib.blake2b(shape.vertices.tobytes() + shape.faces.tobytes(),
                             digest_size=16).hexdigest()
    key = (digest, float(GM), tuple(float(h) for h in heights))
    if key not in _GRADIENT_BOUNDS:
        model = PolyhedronGravity(shape, GM=GM)
        centers = shape.triangles.mean(axis=1)
        pts = np.concatenate([centers + h * shape.face_normals for h in heights])
        _GRADIENT_BOUNDS[key] = float(np.max(np.abs(np.linalg.eigvalsh(model.hessian(pts)))))
    return _GRADIENT_BOUNDS[key]


def lander_side_information(omega: float, gradient: float, safety: float,
                            covers: str = "flown") -> SideInformation:
    """Blocks (position, velocity), drift ``[[0, 1], [ω² + safety·gradient, 2ω]]``, gain 0;
    ``covers`` as :class:`~robust_myopic.side_information.SideInformation`'s."""
    if covers not in COVERS:
        raise InvalidParameterError(f"side_covers must be one of {list(COVERS)}, got {covers!r}")
    return SideInformation(
        [[0.0, 1.0], [omega * omega + safety * gradient, 2.0 * omega]],
        blocks=[[0, 1, 2], [3, 4, 5]], covers="all" if covers == "all" else "flown",
        source=(f"lander: omega = {omega:.6g} rad/s (Coriolis 2 omega, centrifugal omega^2), "
                f"gravity gradient {gradient:.4g} 1/s^2 sampled on the body model x {safety:g}"))
