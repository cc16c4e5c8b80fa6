"""The house rules, checked by package path (``shared/design/architecture.md``).

* The controller side — every module of ``robust_myopic`` outside ``sim/``,
  ``studies/``, ``jobs/``, ``cli.py``, ``plotting.py`` and the package's public
  re-exports in ``__init__.py`` — imports nothing from ``sim/`` (the truth) or
  from the studies, jobs, CLI and plotting.
* ``sim/`` imports nothing from ``solvers/`` (the simulator runs a controller;
  it never picks a formulation).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "robust_myopic"
OUTSIDE = ("sim", "studies", "jobs", "cli", "plotting")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, source: str | None = None) -> set[str]:
    """Absolute names of everything ``path`` imports (top level and inside functions)."""
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text() if source is None else source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            found.add(prefix)
            found.update(f"{prefix}.{alias.name}" for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return found


def role(name: str) -> str:
    parts = name.split(".")
    if len(parts) < 2:
        return "root"
    return parts[1] if parts[1] in OUTSIDE else "controller"


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))
CONTROLLER = [p for p in MODULES if role(module_name(p)) == "controller"
              and p != PACKAGE / "__init__.py"]
SIM = [p for p in MODULES if role(module_name(p)) == "sim"]


def test_the_roles_are_where_the_tree_says():
    names = {module_name(p) for p in CONTROLLER}
    assert {"robust_myopic.learning", "robust_myopic.controller", "robust_myopic.solvers.sampling",
            "robust_myopic.solvers.conic", "robust_myopic.uncertainty"} <= names
    assert "robust_myopic.sim.simulate" in {module_name(p) for p in SIM}


def _forbidden(name: str, rooms: tuple[str, ...]) -> bool:
    parts = name.split(".")
    return parts[0] == "robust_myopic" and len(parts) > 1 and parts[1] in rooms


@pytest.mark.parametrize("path", CONTROLLER, ids=lambda p: module_name(p))
def test_the_controller_side_never_imports_the_truth_or_the_studies(path):
    bad = sorted(m for m in imported_modules(path) if _forbidden(m, OUTSIDE))
    assert not bad, f"{module_name(path)} imports {bad}"


@pytest.mark.parametrize("path", SIM, ids=lambda p: module_name(p))
def test_the_simulator_never_imports_a_solver(path):
    bad = sorted(m for m in imported_modules(path) if _forbidden(m, ("solvers", "studies", "jobs")))
    assert not bad, f"{module_name(path)} imports {bad}"


def test_the_checker_sees_violations_in_relative_and_lazy_imports():
    fake = PACKAGE / "solvers" / "conic" / "fake.py"
    source = "from ...sim import plant\ndef f():\n    from ...studies.bench import x\n"
    names = imported_modules(fake, source)
    assert {"robust_myopic.sim.plant", "robust_myopic.studies.bench"} <= names
    assert sorted(m for m in names if _forbidden(m, OUTSIDE)) == [
        "robust_myopic.sim", "robust_myopic.sim.plant", "robust_myopic.studies.bench",
        "robust_myopic.studies.bench.x"]
