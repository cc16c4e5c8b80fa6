"""Theorem 1 bound against hand-computed values."""

from __future__ import annotations

import pytest

from robust_myopic import RobustMyopicError
from robust_myopic.studies.theory import theorem1_bound


def test_hand_computed_values():
    # m = 1, all ones, Δ = 0: 8 * 2^3 * (4 + 1) = 320
    assert theorem1_bound(L=1, M0=1, M1=1, m=1, delta=1, eps=1, Delta=0) == pytest.approx(320.0)
    # Δ = 1 adds 2 * (3 + 4 * (1 + 4)) = 46
    assert theorem1_bound(L=1, M0=1, M1=1, m=1, delta=1, eps=1, Delta=1) == pytest.approx(366.0)
    # m = 4 (sqrt exact): 24 * 125 * 34 * 0.05 = 5100 plus 4 * (1.5 + 20 * 17) = 1366
    expected = 8 * 2 * 3 * 0.5 * 125 * 34 * 0.05 + 4 * (1.5 + 20 * 17)
    got = theorem1_bound(L=2, M0=3, M1=0.5, m=4, delta=2, eps=0.1, Delta=0.5)
    assert got == pytest.approx(expected) == pytest.approx(6466.0)


@pytest.mark.parametrize(
    "bad, match",
    [({"L": 0}, "L"), ({"eps": -1}, "eps"), ({"delta": 0}, "delta"), ({"Delta": -0.1}, "Delta"),
     ({"m": 0}, "m"), ({"m": 1.5}, "m"), ({"M0": float("nan")}, "M0")],
)
def test_inputs_are_validated(bad, match):
    args = dict(L=1, M0=1, M1=1, m=1, delta=1, eps=1, Delta=0)
    args.update(bad)
    with pytest.raises(RobustMyopicError, match=match):
        theorem1_bound(**args)
