"""Seeded random decision problems for validation and benchmarks.

An instance is a :class:`~robust_myopic.problem.Problem` built exactly as a
controller builds it — observations of one probing cycle, a predictor, a
goodness function with an obstacle placed across the reachable look-ahead
points, an uncertainty set — but drawn from a seeded generator instead of a
simulation, so that hard constraints are active in most instances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .goodness import Goodness, ObstacleRepulsion, TargetDistance
from .inputs import InputBox
from .learning import learn
from .obstacles import Ball, HalfBall, Obstacle
from .prediction import MechanicalPredictor
from .probing import ProbeDesign
from .problem import Problem, build_problem
from .sensing.uncertainty import Bias, Box, Ellipsoid, UncertaintySet

__all__ = ["InstanceSpec", "random_problem"]


@dataclass(frozen=True)
class InstanceSpec:
    """Size of a random instance.

    Attributes
    ----------
    m : int
        Number of inputs (= position dimension of the mechanical system).
    set_kind : str
        ``"box"``, ``"ellipsoid"``, ``"bias"`` or ``"random"`` (drawn per instance).
    uncertain_velocity : bool
        Also perturb velocities (more uncertain scalars K).
    path_samples : int
        Samples per probe of the flown-path check.
    """

    m: int = 2
    set_kind: str = "random"
    uncertain_velocity: bool | None = None
    path_samples: int = 4


def _uncertainty(rng: np.random.Generator, kind: str, n: int, m: int,
                 velocity: bool) -> UncertaintySet:
    pos = rng.uniform(0.05, 0.6, m)
    vel = rng.uniform(0.01, 0.1, m) if velocity else np.zeros(m)
    if kind == "box":
        return Box(np.concatenate([pos, vel]))
    if kind == "bias":
        return Bias(np.concatenate([pos, vel]))
    diag = np.concatenate([pos, vel])
    Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
    P = np.diag(diag)
    P[:m, :m] = Q @ np.diag(pos) @ Q.T
    return Ellipsoid(P)


def random_problem(seed: int, spec: InstanceSpec | None = None) -> Problem:
    """A seeded random robust decision problem (mechanical system, m inputs).

    The state is ``(r, w)`` with ``r, w ∈ R^m``; the true local dynamics are
    affine with a random input matrix; the goodness has a target term, often a
    repulsion term, and a ball or half-ball obstacle placed across the segment
    between the look-ahead points of two random inputs.
    """
    spec = spec or InstanceSpec()
    rng = np.random.default_rng(seed)
    m = spec.m
    n = 2 * m
    eps = float(rng.uniform(0.2, 0.6))
    probes = ProbeDesign.simplex(m, float(rng.uniform(0.05, 0.2)))
    U = InputBox.symmetric(1.0, m)
    base = rng.uniform(-0.4, 0.4, m)
    W = probes.inputs(base)
    G = np.eye(m) + 0.3 * rng.normal(size=(m, m))
    f = 0.2 * rng.normal(size=m)
    x = np.concatenate([rng.normal(size=m) * 5, rng.normal(size=m)])
    Y = [x.copy()]
    for w_in in W:
        acc = f + G @ w_in
        r, v = x[:m], x[m:]
        x = np.concatenate([r + eps * v + 0.5 * eps**2 * acc, v + eps * acc])
        Y.append(x.copy())
    obs = np.array(Y) + 0.01 * rng.normal(size=(m + 2, n))
    model = learn(obs, W, eps, probes)
    horizon = float(rng.uniform(1.5, 4.0))
    predictor = MechanicalPredictor(list(range(m)), list(range(m, n)))
    r, v = obs[-1, :m], obs[-1, m:]

    def look(u: np.ndarray) -> np.ndarray:
        return r + horizon * v + 0.5 * horizon**2 * (f + G @ u)

    u_a, u_b = rng.uniform(-0.8, 0.8, (2, m))
    p_a, p_b = look(u_a), look(u_b)
    center = p_a + rng.uniform(0.3, 0.7) * (p_b - p_a) + 0.3 * rng.normal(size=m)
    radius = float(rng.uniform(0.2, 0.6)) * max(0.5, float(np.linalg.norm(p_b - p_a)))
    obstacle: Obstacle
    if rng.uniform() < 0.5 or m == 1:
        obstacle = Ball(center, radius)
    else:
        obstacle = HalfBall(center, radius, rng.normal(size=m))
    target = p_b + (p_b - center) * rng.uniform(0.2, 1.0)
    terms: list[TargetDistance | ObstacleRepulsion] = [TargetDistance(target)]
    if rng.uniform() < 0.6:
        terms.append(ObstacleRepulsion(center, float(rng.uniform(0.1, 2.0)) * radius**2))
    goodness = Goodness(terms, horizon=horizon, obstacle=obstacle,
                        path_samples=spec.path_samples, margin=0.02)
    kind = spec.set_kind
    if kind == "random":
        kind = str(rng.choice(["box", "ellipsoid", "bias"]))
    velocity = bool(rng.uniform() < 0.3) if spec.uncertain_velocity is None else (
        spec.uncertain_velocity)
    uncertainty = _uncertainty(rng, kind, n, m, velocity)
    return build_problem(model, predictor, goodness, probes, U, uncertainty,
                         reference_u=base)
