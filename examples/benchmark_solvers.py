"""Solver-timing benchmarks (the `robust-myopic bench` job).

Run:  python examples/benchmark_solvers.py [--full] [OUT]

What it should show: per-cycle latency of each formulation on the Example 1 and asteroid
instances beside Clarabel's own floor (overhead ratio), the exact sampling solver's time, and how
latency grows with the number of inputs m, the state dimension n, the uncertain scalars K and the
number of obstacles (polynomial slopes for the conic formulations, steep growth for sampling in m
and K).
"""

from __future__ import annotations

import sys
from pathlib import Path

from robust_myopic.jobs import bench_job

if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--full"]
    bench_job(Path(args[0]) if args else Path("results"), quick="--full" not in sys.argv)
