"""Job ``robust-myopic demo``: the main job for a newcomer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .example1 import example1_job

__all__ = ["demo_job"]


#: The formulation the demo uses (the conic default).
DEMO_FORMULATION = "box-socp"


def demo_job(out: Path, echo: bool = True) -> dict[str, Any]:
    """Example 1 with perfect observations, then nominal vs robust under constant errors.

    Uses the conic default formulation (:data:`DEMO_FORMULATION`). Writes
    ``out/summary.json`` and the figures (see :func:`example1_job`).
    """
    return example1_job(
        Path(out), errors=(0.5, 1.0, 1.5, 2.0, 2.5), delta_ratio=1.5, command="demo",
        formulation=DEMO_FORMULATION, echo=echo,
    )
