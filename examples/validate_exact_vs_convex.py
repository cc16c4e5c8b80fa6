"""Validate the conic formulations against the exact sampling solver.

Run:  python examples/validate_exact_vs_convex.py [N] [OUT]

What it should show: for each of box-socp, ellipsoid-socp, ellipsoid-sdp and cutting-set, 100 % of
certified values below the exact worst case at the same input, 0 unsafe decisions, and the
distribution of the optimality gap (cutting-set's gap is near zero: it joins the terms per
perturbation and certifies the exact worst case; among the per-term bounds ellipsoid-sdp's median
gap is the smallest); for
the few random landing problems, the per-trajectory touchdown columns (`robust-myopic validate`
adds every cycle of robust landings); the same on the model-error family, random problems whose
flown path is inflated by the model-error radius of random side information; and on the
squashed-probe family, whose probes are a simplex squashed to condition number 10 or 30 (where
the per-term bounds can sit in a worse basin than the exact optimum).

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 makes N default to 3, with 2 Example 1 cycles, one
random landing problem, 2 model-error problems and 2 squashed-probe problems.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from robust_myopic.jobs import validate_job

if __name__ == "__main__":
    smoke = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"
    n = int(sys.argv[1]) if len(sys.argv) > 1 else (3 if smoke else 40)
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("results")
    # a short Example 1 run keeps the example quick; `robust-myopic validate` does the full set
    validate_job(out, instances=n, example1_errors=(1.5,), example1_cycles=2 if smoke else 10,
                 landing_errors=(), landing_instances=1 if smoke else 5,
                 model_error_instances=2 if smoke else 10, squashed_instances=2 if smoke else 10)
