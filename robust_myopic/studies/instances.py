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

from .._validate import positive_float
from ..errors import InvalidParameterError
from ..goodness import Goodness, ObstacleRepulsion, TargetDistance
from ..inputs import InputBox
from ..learning import learn
from ..obstacles import Ball, HalfBall, Obstacle, Union
from ..prediction import FirstOrderPredictor, MechanicalPredictor
from ..probing import ProbeDesign
from ..problem import Problem, build_problem
from ..side_information import SideInformation
from ..uncertainty import Bias, Box, Ellipsoid, UncertaintySet

__all__ = ["SQUASHED_CONDITIONS", "SQUASHED_ROTATION", "InstanceSpec", "random_problem",
           "squashed_probes", "squashed_problem"]

#: Condition numbers of the squashed-probe family (:func:`squashed_problem`), taken in turn.
SQUASHED_CONDITIONS = (10.0, 30.0)

#: Rotation (rad) of the squashed probe simplex in the first two input axes.
SQUASHED_ROTATION = 0.6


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
    n_states : int or None
        If given, a first-order system with this many states (position = the
        first two) instead of the mechanical one.
    velocity_samples : int or None
        With a box set: perturb the velocities of this many samples (sets K).
    obstacles : int
        Number of ball obstacles (a union when > 1).
    side_information : bool
        Give the problem random side information (blocks position, velocity; Lipschitz
        constants of the acceleration up to 0.05 in the position and 0.1 in the velocity):
        the flown path's check points are inflated by the model-error radius.
    probe_condition : float or None
        If given, the probe simplex is squashed along its last axis until the condition
        number of its difference matrix is this (:func:`squashed_probes`) — probes a user
        may choose, which leave the learned model's uncertainty elongated.
    probe_rotation : float
        With ``probe_condition``: the squashed simplex is rotated by this angle (rad) in
        the first two input axes.
    """

    m: int = 2
    set_kind: str = "random"
    uncertain_velocity: bool | None = None
    path_samples: int = 4
    n_states: int | None = None
    velocity_samples: int | None = None
    obstacles: int = 1
    side_information: bool = False
    probe_condition: float | None = None
    probe_rotation: float = 0.0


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


def squashed_probes(m: int, size: float, condition: float, rotation: float = 0.0) -> ProbeDesign:
    """A regular probe simplex of radius ``size`` squashed along its last axis so that the
    condition number of its difference matrix is ``condition``, then rotated by
    ``rotation`` (rad) in the first two input axes.

    Raises
    ------
    InvalidParameterError
        ``condition`` is not above the regular simplex's own condition number (nothing to
        squash), or ``m`` is below 2 (one input has no axis to squash against).
    """
    if m < 2:
        raise InvalidParameterError(f"squashed probes need m >= 2 inputs, got m={m}")
    regular = ProbeDesign.simplex(m, size).offsets
    target = positive_float(condition, "probe_condition")

    def cond(scale: float) -> float:
        squashed = regular.copy()
        squashed[:, -1] *= scale
        return float(np.linalg.cond((squashed[1:] - squashed[0]).T))

    if target <= cond(1.0) * (1 + 1e-9):
        raise InvalidParameterError(
            f"probe_condition must exceed the regular simplex's {cond(1.0):.4g} for m={m}, "
            f"got {condition}; pass a larger condition number (e.g. 10) or None")
    low, high = 0.0, 1.0  # cond decreases in the scale of the squashed axis
    for _ in range(100):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if cond(mid) > target else (low, mid)
    offsets = regular.copy()
    offsets[:, -1] *= 0.5 * (low + high)
    c, s = np.cos(rotation), np.sin(rotation)
    turn = np.eye(m)
    turn[:2, :2] = [[c, -s], [s, c]]
    return ProbeDesign(offsets @ turn.T)


def squashed_problem(seed: int, index: int = 0) -> Problem:
    """The squashed-probe family: ``random_problem(seed, InstanceSpec(set_kind="box",
    uncertain_velocity=False))`` whose probes are a simplex squashed to the condition number
    ``SQUASHED_CONDITIONS[index % 2]`` and rotated by :data:`SQUASHED_ROTATION` in the
    first two input axes (:func:`squashed_probes`) — the case where the conic step's
    linearisation from the previous decision sits in a poor basin of the free space."""
    condition = SQUASHED_CONDITIONS[index % len(SQUASHED_CONDITIONS)]
    return random_problem(seed, InstanceSpec(set_kind="box", uncertain_velocity=False,
                                             probe_condition=condition,
                                             probe_rotation=SQUASHED_ROTATION))


def _first_order_problem(seed: int, spec: InstanceSpec) -> Problem:
    """A first-order system ``x' = f + G u`` with ``n`` states (scaling in n)."""
    rng = np.random.default_rng(seed)
    n, m = int(spec.n_states or 2), spec.m
    eps = 0.4
    probes = ProbeDesign.simplex(m, 0.1)
    W = probes.inputs(rng.uniform(-0.3, 0.3, m))
    G = rng.normal(size=(n, m))
    f = 0.2 * rng.normal(size=n)
    x = rng.normal(size=n) * 3
    Y = [x.copy()]
    for w_in in W:
        x = x + eps * (f + G @ w_in)
        Y.append(x.copy())
    model = learn(np.array(Y), W, eps, probes)
    horizon = 2.0
    look = Y[-1][:2] + horizon * (f[:2] + G[:2] @ np.zeros(m))
    obstacle = Ball(look + rng.normal(size=2) * 0.5, 0.8)
    goodness = Goodness([TargetDistance(look + rng.normal(size=2) * 3)], horizon=horizon,
                        obstacle=obstacle, path_samples=spec.path_samples, margin=0.02)
    radii = np.zeros(n)
    radii[:2] = 0.1
    return build_problem(model, FirstOrderPredictor([0, 1]), goodness, probes,
                         InputBox.symmetric(1.0, m), Box(radii))


def random_problem(seed: int, spec: InstanceSpec | None = None) -> Problem:
    """A seeded random robust decision problem (mechanical system, m inputs).

    The state is ``(r, w)`` with ``r, w ∈ R^m``; the true local dynamics are
    affine with a random input matrix; the goodness has a target term, often a
    repulsion term, and a ball or half-ball obstacle placed across the segment
    between the look-ahead points of two random inputs.
    """
    spec = spec or InstanceSpec()
    if spec.n_states is not None:
        return _first_order_problem(seed, spec)
    rng = np.random.default_rng(seed)
    m = spec.m
    n = 2 * m
    eps = float(rng.uniform(0.2, 0.6))
    size = float(rng.uniform(0.05, 0.2))
    probes = (ProbeDesign.simplex(m, size) if spec.probe_condition is None
              else squashed_probes(m, size, spec.probe_condition, spec.probe_rotation))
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
    if spec.obstacles > 1:
        spread = rng.normal(size=(spec.obstacles - 1, m)) * radius * 2.5
        obstacle = Union([Ball(center, radius)] + [Ball(center + d, radius * 0.5) for d in spread])
    elif rng.uniform() < 0.5 or m == 1:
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
    uncertainty: UncertaintySet
    if spec.velocity_samples is not None:
        radii = np.zeros((m + 2, n))
        radii[:, :m] = rng.uniform(0.05, 0.3, m)
        radii[m + 2 - spec.velocity_samples :, m:] = rng.uniform(0.01, 0.05, m)
        uncertainty = Box(radii)
    else:
        uncertainty = _uncertainty(rng, kind, n, m, velocity)
    side = None
    if spec.side_information:
        side = SideInformation([[0.0, 1.0], [float(rng.uniform(0.0, 0.05)),
                                             float(rng.uniform(0.0, 0.1))]],
                               blocks=[list(range(m)), list(range(m, n))], source="random")
    return build_problem(model, predictor, goodness, probes, U, uncertainty,
                         reference_u=base, side_information=side)
