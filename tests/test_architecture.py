"""Invariant 1: the controller side never imports the truth (robust_myopic.plant)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "robust_myopic"
CONTROLLER_SIDE = [
    "learning.py", "prediction.py", "goodness.py", "problem.py", "decision.py", "safety.py",
    "worst_case.py", "controller.py", "probing.py", "inputs.py", "obstacles.py",
]


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            found.add(("." * node.level) + (node.module or ""))
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return found


def test_controller_modules_do_not_import_the_plant():
    files = [PACKAGE / f for f in CONTROLLER_SIDE]
    files += sorted((PACKAGE / "solvers").rglob("*.py"))
    files += sorted((PACKAGE / "sensing").rglob("uncertainty.py"))
    for path in files:
        for module in imported_modules(path):
            assert "plant" not in module, f"{path.name} imports {module}"
