"""Job ``robust-myopic demo``: the main job for a newcomer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .asteroid import asteroid_job
from .common import format_table, write_page, write_summary
from .example1 import example1_job

__all__ = ["DEMO_FORMULATION", "demo_job"]

#: The formulation the demo uses (the conic default).
DEMO_FORMULATION = "box-socp"

_COLUMNS = ("scenario", "controller", "error", "delta", "collided", "min_clearance",
            "final_distance", "landing_error", "solve_time_median_s")


def demo_job(out: Path, echo: bool = True) -> dict[str, Any]:
    """Example 1 (perfect, then nominal vs robust under five constant errors) and a short
    Bennu landing on the default body (perfect, nominal and robust with e = 4 m on z).

    Uses the conic default formulation (:data:`DEMO_FORMULATION`). Writes
    ``out/summary.json`` with every run, and each part's figures and summary in
    ``out/example1/`` and ``out/asteroid/``.
    """
    out = Path(out)
    ex1 = example1_job(out / "example1", errors=(0.5, 1.0, 1.5, 2.0, 2.5), delta_ratio=1.5,
                       formulation=DEMO_FORMULATION, command="demo", echo=False)
    ast = asteroid_job(out / "asteroid", errors=(4.0,), delta_ratio=2.0,
                       formulations=(DEMO_FORMULATION,), command="demo", echo=False)
    runs = ex1["runs"] + ast["runs"]
    figures = [f"example1/{f}" for f in ex1["figures"]] + [f"asteroid/{f}" for f in ast["figures"]]
    parameters = {"formulation": DEMO_FORMULATION, "example1": ex1["parameters"],
                  "asteroid": ast["parameters"]}
    notes = ex1["warnings"] + ast["warnings"]
    write_summary(out, "summary.json", "demo", parameters,
                  {"runs": runs, "figures": figures, "warnings": notes})
    table = format_table(runs, _COLUMNS)
    write_page(out, "summary.md", table)
    if echo:
        print(table)
        print(f"wrote {out / 'summary.json'}, summary.md and {len(figures)} figures")
    return {"command": "demo", "parameters": parameters, "runs": runs, "figures": figures,
            "warnings": notes}
