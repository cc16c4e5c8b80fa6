"""Probe designs and the input set."""

from __future__ import annotations

import numpy as np
import pytest

from robust_myopic import IllConditionedProbesError, InputBox, InvalidParameterError, ProbeDesign


@pytest.mark.parametrize("m", [1, 2, 3, 5])
def test_centered_simplex_is_regular_and_centered(m):
    p = ProbeDesign.simplex(m, 0.3)
    assert p.offsets.shape == (m + 1, m)
    np.testing.assert_allclose(p.offsets.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(p.offsets, axis=1), 0.3, atol=1e-12)
    d = np.linalg.norm(p.offsets[:, None] - p.offsets[None], axis=-1)
    off = d[~np.eye(m + 1, dtype=bool)]
    np.testing.assert_allclose(off, off[0])
    assert p.condition_number < 10


def test_rank_deficient_probes_name_the_condition_number():
    with pytest.raises(IllConditionedProbesError, match="condition number"):
        ProbeDesign([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(IllConditionedProbesError, match="condition number"):
        ProbeDesign([[0.0, 0.0], [1.0, 0.0], [1.0, 1e-9]])


def test_decision_set_keeps_every_probe_inside_U():
    U = InputBox([-1.0, -2.0], [1.0, 2.0])
    p = ProbeDesign.simplex(2, 0.25)
    D = p.decision_set(U)
    for u in D.grid(7):
        assert U.contains(p.inputs(u))
    with pytest.raises(InvalidParameterError, match="probe"):
        ProbeDesign.simplex(2, 5.0).decision_set(U)


def test_probe_outside_U_is_rejected():
    U = InputBox.symmetric(1.0, 2)
    p = ProbeDesign.simplex(2, 0.1)
    with pytest.raises(InvalidParameterError, match="leave U"):
        p.check_inside([0.99, 0.0], U)
