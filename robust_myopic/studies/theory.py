"""The paper's suboptimality bound (Theorem 1)."""

from __future__ import annotations

import math

from .._validate import positive_float, positive_int

__all__ = ["theorem1_bound"]


def theorem1_bound(
    *, L: float, M0: float, M1: float, m: int, delta: float, eps: float, Delta: float
) -> float:
    """Theorem 1 of Ge, Ornik & Topcu: bound on the suboptimality of robust myopic control.

    .. math::

        8 L M_0 M_1 (m+1)^3 (4 m^{3/2} + δ) \\frac{ε}{δ}
        + 2 L \\left(3Δ + \\frac{4Δ}{ε}\\left(1 + \\frac{4 m \\sqrt{m}}{δ}\\right)\\right)

    Parameters
    ----------
    L : float
        Lipschitz constant of the goodness function (> 0).
    M0, M1 : float
        Bound and Lipschitz constant of ``f`` and every ``g_i`` (> 0).
    m : int
        Number of inputs (>= 1).
    delta : float
        Size δ of the probe inputs (> 0).
    eps : float
        Probe duration ε (> 0).
    Delta : float
        Observation-error bound Δ (>= 0).

    Returns
    -------
    float
        The bound on ``|G(u+) - max_u G(u)|`` at the end of each learning cycle.
    """
    L = positive_float(L, "L")
    M0 = positive_float(M0, "M0")
    M1 = positive_float(M1, "M1")
    m = positive_int(m, "m")
    delta = positive_float(delta, "delta")
    eps = positive_float(eps, "eps")
    Delta = positive_float(Delta, "Delta", allow_zero=True)
    learning = 8.0 * L * M0 * M1 * (m + 1) ** 3 * (4.0 * m**1.5 + delta) * eps / delta
    lam = 1.0 + 4.0 * m * math.sqrt(m) / delta
    observation = 2.0 * L * (3.0 * Delta + 4.0 * Delta / eps * lam)
    return learning + observation
