"""Solver-timing benchmarks (the `robust-myopic bench` job).

Run:  python examples/benchmark_solvers.py [--full] [OUT]

What it should show: per-cycle latency and whole-decision time of each formulation on the
Example 1 and asteroid instances (and, outside the smoke size, the guarded landing and the Nolan
mesh when its file is present) beside Clarabel's own floor (overhead and decision/floor ratios),
the exact sampling solver's time, and how
latency grows with the number of inputs m, the state dimension n, the uncertain scalars K and the
number of obstacles (polynomial slopes for the conic formulations, steep growth for sampling in m
and K).

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 uses a config even smaller than the quick one.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from robust_myopic.jobs import BenchConfig, bench_job

#: Smoke-test size: two cycles per scenario, two sizes per growth family, one repeat, the two
#: base families only.
SMOKE_CONFIG = BenchConfig(example1_cycles=2, asteroid_cycles=1, repeats=1, sampling_problems=1,
                           matched_problems=1, scaling_instances=1, inputs=(1, 2), states=(2, 4),
                           velocity_samples=(0, 1), obstacles=(1, 2), families=())

if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--full"]
    smoke = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"
    bench_job(Path(args[0]) if args else Path("results"), quick="--full" not in sys.argv,
              config=SMOKE_CONFIG if smoke else None)
