"""The README's Python examples run as written, and the documented module table matches the
tree (keeps the documentation true)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from robust_myopic import available_formulations


def test_readme_python_example_runs(capsys):
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S)
    assert block is not None
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)
    lines = capsys.readouterr().out.splitlines()
    # the printed formulation list is the one the comment in the README shows
    comment = re.search(r"print\(available_formulations\(\)\)\s*#\s*(\[.*?\])", block.group(1))
    assert comment is not None and lines[0] == comment.group(1) == str(available_formulations())
    # the run did not collide, checked on the true path against the half-disk itself
    record, obstacle = namespace["record"], namespace["obstacle"]
    center, radius = obstacle.center, obstacle.radius
    rel = record.positions - center
    inside = (np.linalg.norm(rel, axis=1) < radius) & (rel @ obstacle.normal > 0)
    assert not inside.any()
    final = float(np.linalg.norm(record.positions[-1] - np.array([0.0, 0.0])))
    collided, distance = lines[1].split()
    assert collided == "False" and float(distance) == final


ROOT = Path(__file__).resolve().parents[2]


def _module_table() -> dict[str, str]:
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text.split("## What is in the package", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    return {cell: row for row in rows for cell in re.findall(r"`([^`]+)`", row.split("|")[1])}


def test_the_documented_module_table_matches_the_tree():
    package = Path(__file__).resolve().parents[2] / "robust_myopic"
    table = _module_table()
    entries = {p.name + ("/" if p.is_dir() else "") for p in package.iterdir()
               if p.name not in ("__init__.py", "py.typed", "__pycache__")}
    # the solver rooms have rows of their own
    entries |= {"solvers/exact/", "solvers/conic/", "solvers/codegen/"}
    assert entries == set(table), (sorted(entries - set(table)), sorted(set(table) - entries))
    # every module of a listed sub-package is named in its row
    for folder in ("solvers/exact/", "solvers/conic/", "solvers/codegen/", "obstacles/",
                   "goodness/", "sim/", "studies/"):
        row = table[folder]
        for path in (package / folder).iterdir():
            if path.name in ("__init__.py", "__pycache__"):
                continue
            stem = path.stem if path.suffix == ".py" else path.name
            if folder == "solvers/conic/" and stem in ("box_socp", "ellipsoid_socp",
                                                        "ellipsoid_sdp", "cutting_set"):
                continue  # "one module per formulation"
            assert stem in row, f"{folder}{path.name} is not described in docs/architecture.md"


def test_readme_own_system_snippet_runs(capsys):
    """Issue 31: a user's own system from the README alone — the snippet runs as written, its
    run is safe on the true path (checked here against the disk itself), its errors inside the
    set, and it ends near the target."""
    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = text.split("**Your own system**", 1)[1]
    block = re.search(r"```python\n(.*?)```", section, re.S)
    assert block is not None and len(block.group(1).splitlines()) <= 30
    namespace: dict = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)
    run, disk = namespace["run"], namespace["disk"]
    gap = np.linalg.norm(run.positions - disk.center, axis=1) - disk.radius
    assert gap.min() > 0.0
    assert run.delta_covers_error is True
    final = float(np.linalg.norm(run.positions[-1]))
    collided, clearance, distance = capsys.readouterr().out.split()
    assert collided == "False" and float(distance) == round(final, 2) and final < 5.0
    assert float(clearance) == round(run.min_clearance, 2)


def _block_after(marker: str, page: str = "README.md") -> str:
    text = (ROOT / page).read_text()
    block = re.search(r"```python\n(.*?)```", text.split(marker, 1)[1], re.S)
    assert block is not None
    return block.group(1)


@pytest.mark.extras
def test_readme_python_control_snippet_runs(capsys):
    """The guide's python-control snippet (at most 10 lines) runs after the README's own-system
    one as written:
    its plant is the own-system truth (the derivatives agree), its run safe on the true path,
    its errors inside the set, and it ends near the target."""
    pytest.importorskip("control", minversion="0.10",
                        reason="needs python-control, the optional [control] extra")
    snippet = _block_after("**A python-control system**", "docs/guide/own-system.md")
    assert len(snippet.splitlines()) <= 10
    namespace: dict = {}
    exec(compile(_block_after("**Your own system**"), "README.md", "exec"), namespace)
    first = namespace["run"]
    exec(compile(snippet, "README.md", "exec"), namespace)
    run, disk, native = namespace["run"], namespace["disk"], namespace["plant"]
    assert run is not first and len(run.cycles) == 40
    adapted = namespace["ControlSystemPlant"](namespace["hover"])
    rng = np.random.default_rng(0)
    for x, u in zip(rng.normal(0, 3, (20, 4)), rng.uniform(-1, 1, (20, 2)), strict=True):
        np.testing.assert_allclose(adapted.derivative(x, u), native.derivative(x, u),
                                   rtol=1e-13, atol=1e-15)
    gap = np.linalg.norm(run.positions - disk.center, axis=1) - disk.radius
    assert gap.min() > 0.0 and run.delta_covers_error is True
    assert float(np.linalg.norm(run.positions[-1])) < 5.0
    capsys.readouterr()


def test_the_guide_shows_the_readme_own_system_snippet_unchanged():
    """The own-system page repeats the README's snippet; the two cannot drift apart."""
    assert _block_after("**Your own system**", "docs/guide/own-system.md") == _block_after(
        "**Your own system**")
