"""Containment of uncertainty sets: is every perturbation an error model can produce inside
the set a controller certifies against (:func:`covers`)."""

from __future__ import annotations

import itertools

import numpy as np

from .uncertainty import Bias, Box, Ellipsoid, UncertaintySet

__all__ = ["covers"]


#: Most vertices :func:`covers` enumerates to test a zonotope against an ellipsoid.
_MAX_COVER_VERTICES = 1 << 16


def covers(outer: UncertaintySet, inner: UncertaintySet, n_states: int,
           n_samples: int) -> bool | None:
    """Whether every perturbation of ``inner`` lies in ``outer`` (None: not decided).

    Exact for an ``inner`` :class:`Box` or :class:`Bias` (a zonotope): against a
    :class:`Box` by the support function on every coordinate; against a :class:`Bias` by
    requiring every sample to share the offset; against an :class:`Ellipsoid` by its
    vertices, sample by sample (None beyond 2^16 of them). Other pairs return None.
    """
    gen = inner.generator(n_states, n_samples)
    T = gen.T
    if not gen.is_box:
        return None
    if isinstance(outer, Box):
        reach = np.abs(T).sum(axis=1).reshape(n_samples, n_states)
        return bool(np.all(reach <= outer.full_radii(n_states, n_samples) + 1e-12))
    if isinstance(outer, Bias):
        rows = T.reshape(n_samples, n_states, -1)
        same = bool(np.allclose(rows, rows[0][None], atol=1e-12))
        reach = np.abs(rows[0]).sum(axis=1)
        return same and bool(np.all(reach <= outer.sample_bounds(n_states) + 1e-12))
    if isinstance(outer, Ellipsoid):
        mats = outer.shape_blocks(n_states, n_samples)
        rows = T.reshape(n_samples, n_states, -1)
        for P, Tk in zip(mats, rows, strict=True):
            cols = Tk[:, np.any(Tk != 0, axis=0)]
            if 2 ** cols.shape[1] > _MAX_COVER_VERTICES:
                return None
            signs = np.array(list(itertools.product((-1.0, 1.0), repeat=cols.shape[1])))
            verts = signs.reshape(-1, cols.shape[1]) @ cols.T
            z, *_ = np.linalg.lstsq(P, verts.T, rcond=None)
            if (np.abs(P @ z - verts.T).max(initial=0.0) > 1e-9
                    or np.linalg.norm(z, axis=0).max(initial=0.0) > 1 + 1e-9):
                return False
        return True
    return None
