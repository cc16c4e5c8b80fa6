"""The README's Python example runs as written (keeps the documentation true)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from robust_myopic import available_formulations


def test_readme_python_example_runs(capsys):
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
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
