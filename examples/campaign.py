"""A small Monte Carlo safety campaign through a local process pool (resumable).

Run:  python examples/campaign.py [RUNS] [OUT]

What it should show: across the four observation-error models, the robust controller with
Δ >= the true error bound never collides, while the nominal controller collides in many runs.
Rerunning with the same OUT resumes: finished runs are skipped.

Smoke size: ROBUST_MYOPIC_EXAMPLE_SMOKE=1 makes RUNS default to 2, with 4 cycles instead of 20.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from robust_myopic.jobs import campaign_job

if __name__ == "__main__":
    smoke = os.environ.get("ROBUST_MYOPIC_EXAMPLE_SMOKE") == "1"
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else (2 if smoke else 16)
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("results/campaign")
    campaign_job(out, scenario="example1", runs=runs, formulations=("box-socp",),
                 cycles=4 if smoke else 20)
