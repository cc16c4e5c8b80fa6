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
import subprocess
import sys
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
    assert {"robust_myopic.learning", "robust_myopic.controller",
            "robust_myopic.solvers.exact.sampling",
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


SIDE_ROOMS = ("sim", "studies", "jobs", "codegen", "plotting", "cli")


def test_importing_the_controller_loads_nothing_of_the_simulator_studies_or_codegen():
    code = ("import robust_myopic.controller, sys; "
            "print(' '.join(sorted(m for m in sys.modules if m.startswith('robust_myopic'))))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, cwd=PACKAGE.parent)
    loaded = done.stdout.split()
    assert "robust_myopic.controller" in loaded and "robust_myopic.solvers.conic.base" in loaded
    bad = [m for m in loaded if any(part in SIDE_ROOMS for part in m.split(".")[1:])]
    assert not bad, f"import robust_myopic.controller loads {bad}"


def test_lazy_root_names_still_resolve():
    import robust_myopic

    assert robust_myopic.run_closed_loop.__module__ == "robust_myopic.sim.simulate"
    assert robust_myopic.theorem1_bound.__module__ == "robust_myopic.studies.theory"
    assert "RunRecord" in dir(robust_myopic)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = robust_myopic.nope


def _import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in the file, TYPE_CHECKING too)."""
    names = {module_name(p): p for p in MODULES}
    graph: dict[str, set[str]] = {}
    for name, path in names.items():
        targets = set()
        for imported in imported_modules(path):
            if imported in names:
                targets.add(imported)
            elif imported.rsplit(".", 1)[0] in names:  # "from .x import name"
                targets.add(imported.rsplit(".", 1)[0])
        graph[name] = targets - {name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_not_even_under_type_checking():
    assert _cycles(_import_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_module_over_400_lines_and_no_function_over_80():
    long_modules, long_functions = [], []
    for path in MODULES:
        text = path.read_text()
        if text.count("\n") > 400:
            long_modules.append(f"{module_name(path)} ({text.count(chr(10))})")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > 80:
                    long_functions.append(f"{module_name(path)}.{node.name} ({n})")
    assert not long_modules and not long_functions, (long_modules, long_functions)
