"""Several polytopes queried at once: every query equals the piece's own, and the batched
robust half-spaces equal the per-piece ones (same candidates, same choice)."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic.errors import InvalidParameterError, RobustMyopicError
from robust_myopic.obstacles import Ball, Polytope, glideslope_guard
from robust_myopic.obstacles.stack import PolytopeStack, stack_of
from robust_myopic.solvers.exact import robust_halfspaces
from robust_myopic.solvers.exact.separation import (
    robust_halfspaces_stack,
    segment_polytope_closest,
    segment_stack_closest,
)


def random_polytope(rng: np.random.Generator) -> Polytope:
    """A random bounded polytope (4–9 tangent planes of a ball, in a box): sizes differ."""
    normals = rng.normal(size=(int(rng.integers(4, 10)), 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    center = rng.normal(size=3) * 3.0
    box = [(s * np.eye(3)[i], float(s * center[i] - 2.5)) for i in range(3) for s in (1, -1)]
    return Polytope(box + [(-n, float(-n @ center - rng.uniform(0.5, 2.0))) for n in normals])


@pytest.fixture(scope="module")
def pieces() -> list[Polytope]:
    rng = np.random.default_rng(7)
    return [random_polytope(rng) for _ in range(5)] + list(
        glideslope_guard(np.zeros(3), np.array([0.0, 0.1, 1.0])).pieces[:3])


def test_padding_really_pads(pieces):
    stack = PolytopeStack.of(pieces)
    sizes = {p._offsets.size for p in pieces}
    assert len(sizes) > 1 and stack.offsets.shape[1] == max(sizes)
    assert stack.vertices.shape[1] == max(p.vertices.shape[0] for p in pieces)


def test_every_query_equals_the_pieces_own(pieces):
    stack = PolytopeStack.of(pieces)
    rng = np.random.default_rng(3)
    which = rng.integers(len(pieces), size=600)
    pts = rng.normal(size=(600, 3)) * 6.0
    dirs = rng.normal(size=(600, 3))
    for q, piece in enumerate(pieces):
        k = which == q
        np.testing.assert_allclose(stack.violation(which[k], pts[k]),
                                   np.max(piece._offsets - pts[k] @ piece._normals.T, axis=1),
                                   atol=1e-12)
        np.testing.assert_allclose(stack.project(which[k], pts[k]), piece.project(pts[k]),
                                   atol=1e-12)
        np.testing.assert_allclose(stack.signed_distance(which[k], pts[k]),
                                   piece.signed_distance(pts[k]), atol=1e-12)
        np.testing.assert_allclose(stack.support_value(which[k], dirs[k]),
                                   piece.support_value(dirs[k]), atol=1e-12)
    assert np.any(stack.signed_distance(which, pts) < 0)  # some points inside, some not
    assert np.any(stack.signed_distance(which, pts) > 0)


def test_segment_closest_of_the_stack_is_each_pieces_own(pieces):
    stack = PolytopeStack.of(pieces)
    rng = np.random.default_rng(11)
    which = rng.integers(len(pieces), size=400)
    c = rng.normal(size=(400, 3)) * 6.0
    e = rng.normal(size=(400, 3)) * rng.uniform(0.1, 4.0, size=(400, 1))
    x = segment_stack_closest(stack, which, c, e)
    for q, piece in enumerate(pieces):
        k = which == q
        own = segment_polytope_closest(piece, c[k], e[k])
        # same nearest point, or (a tie along a face) one at the same signed distance
        np.testing.assert_allclose(piece.signed_distance(x[k]), piece.signed_distance(own),
                                   atol=1e-9)


def test_batched_robust_halfspaces_equal_the_per_piece_ones(pieces):
    stack = PolytopeStack.of(pieces)
    rng = np.random.default_rng(5)
    n = 500
    which = rng.integers(len(pieces), size=n)
    c = rng.normal(size=(n, 3)) * 5.0
    E = rng.normal(size=(n, 3, 1)) * rng.uniform(0.1, 2.0, size=(n, 1, 1))
    slices = [slice(0, 1)]
    a, b, slack = robust_halfspaces_stack(stack, which, c, E, slices, refine_below=1.0)
    refined = 0
    for q, piece in enumerate(pieces):
        k = which == q
        a_q, b_q, s_q = robust_halfspaces(piece, c[k], E[k], slices, refine_below=1.0)
        np.testing.assert_allclose(slack[k], s_q, atol=1e-9)
        np.testing.assert_allclose(b[k], b_q, atol=1e-9)
        np.testing.assert_allclose(a[k], a_q, atol=1e-9)
        # each half-space leaves its piece out
        assert np.all(piece.vertices @ a[k].T <= b[k] + 1e-9)
        facets = np.max(-c[k] @ piece._normals.T - np.abs(-E[k][:, :, 0] @ piece._normals.T)
                        + piece._offsets, axis=1)
        refined += int(np.sum(s_q > facets + 1e-9))  # a direction better than any facet
    assert refined > 20


def test_bad_input_names_the_fix():
    with pytest.raises(InvalidParameterError, match="Polytope"):
        PolytopeStack.of([])
    with pytest.raises(InvalidParameterError, match="Polytope"):
        PolytopeStack.of([Ball(np.zeros(3), 1.0)])
    piece = glideslope_guard(np.zeros(3), np.array([0.0, 0.0, 1.0])).pieces[0]
    stack = stack_of((piece,))
    assert stack_of((piece,)) is stack  # built once
    with pytest.raises(InvalidParameterError, match="one uncertain scalar") as err:
        robust_halfspaces_stack(stack, np.zeros(2, dtype=int), np.zeros((2, 3)),
                                np.zeros((2, 3, 2)), [slice(0, 2)])
    assert isinstance(err.value, RobustMyopicError) and isinstance(err.value, ValueError)
