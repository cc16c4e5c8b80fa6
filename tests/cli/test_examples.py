"""Every example in examples/ runs, at its smoke size, and prints what it claims to show.

Each example is run as a script (``ROBUST_MYOPIC_EXAMPLE_SMOKE=1``) in a fresh working
directory with an output folder under ``tmp_path``; the checks parse the numbers it prints.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from robust_myopic import Ball, load_run
from robust_myopic.solvers import formulations_tagged

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TIMEOUT_S = 180

NUMBER = r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?"


def table_rows(stdout: str) -> list[dict[str, str]]:
    """The rows of the first Markdown table printed (its contiguous ``|`` lines)."""
    block: list[str] = []
    for line in stdout.splitlines():
        if line.startswith("|"):
            block.append(line)
        elif block:
            break
    assert len(block) >= 2, stdout
    split = [[c.strip() for c in line.strip().strip("|").split("|")] for line in block]
    head, rows = split[0], split[2:]  # split[1] is the |---| rule
    return [dict(zip(head, row, strict=True)) for row in rows]


CYCLE_LINE = (rf"^cycle\s+(\d+)\s+u=\(({NUMBER}), ({NUMBER})\)\s+status=(\w+).*"
              rf"distance=\s*({NUMBER}) m\s+clearance=\s*({NUMBER}) m")


def cycle_lines(stdout: str) -> list[tuple[int, float, float, str, float, float]]:
    """The per-cycle lines of the hovercraft examples: (cycle, u1, u2, status, distance,
    clearance)."""
    return [(int(c), float(u1), float(u2), s, float(d), float(cl))
            for c, u1, u2, s, d, cl in re.findall(CYCLE_LINE, stdout, re.M)]


def check_plant_run(stdout: str, out: Path, stem: str) -> None:
    """An example that hands the hovercraft to ``run_closed_loop``: its cycle lines, its
    summary, and the saved record (read back, its metrics recomputed from the true path)."""
    cycles = cycle_lines(stdout)
    assert [c[0] for c in cycles] == list(range(1, 11)), stdout
    assert all(abs(u1) <= 1.0 and abs(u2) <= 1.0 for _, u1, u2, *_ in cycles)
    summary = re.search(
        rf"^summary: collided: (yes|no); min clearance ({NUMBER}) m; final distance "
        rf"({NUMBER}) m \(start ({NUMBER}) m\); errors inside the set: (yes|no); "
        rf"fallback cycles (\d+)/(\d+)", stdout, re.M)
    assert summary is not None, stdout
    collided, clearance, final, start = (summary.group(i) for i in (1, 2, 3, 4))
    assert collided == "no" and float(clearance) > 0.0
    assert float(final) < float(start) - 20.0 and summary.group(5) == "yes"
    assert int(summary.group(7)) == 10
    run = load_run(out, stem)
    positions = run.positions
    assert float(final) == pytest.approx(np.linalg.norm(positions[-1]), abs=0.005)
    ball = Ball([30.0, 2.0], 8.0)  # the example's disk: the minimum clearance recomputed
    gap = ball.segment_distance(positions[:-1], positions[1:]).min()
    assert float(clearance) == pytest.approx(gap, abs=0.0005)
    assert cycles[-1][4] == pytest.approx(np.linalg.norm(positions[-1]), abs=0.005)


def check_custom_system(stdout: str, out: Path) -> None:
    assert "ControlAffineSystem + run_closed_loop" in stdout
    check_plant_run(stdout, out, "custom_system")


def check_python_control(stdout: str, out: Path) -> None:
    if importlib.util.find_spec("control") is None:
        assert stdout.startswith("skipped: this example needs python-control")
        assert "python -m pip install -e '.[control]'" in stdout and not out.exists()
        return
    head = re.search(r"^python-control [\d.]+: NonlinearIOSystem 'hovercraft', 4 states, "
                     r"2 inputs, .*the plant's params \{'drag': 0.02, 'wind_y': -0.04\}",
                     stdout, re.M)
    assert head is not None, stdout
    check_plant_run(stdout, out, "python_control_system")


def check_custom_system_by_hand(stdout: str, out: Path) -> None:
    cycles = re.findall(rf"^cycle\s+(\d+)\s+u=\(({NUMBER}), ({NUMBER})\)", stdout, re.M)
    assert [int(c[0]) for c in cycles] == list(range(1, 11))
    for _, u1, u2 in cycles:  # inputs inside the input box
        assert abs(float(u1)) <= 1.0 and abs(float(u2)) <= 1.0
    summary = re.search(
        rf"^summary: .*distance ({NUMBER}) m -> ({NUMBER}) m\).*"
        rf"min clearance ({NUMBER}) m\); fallback cycles (\d+)/(\d+)", stdout, re.M)
    assert summary is not None, stdout
    start, final, clearance = (float(summary.group(i)) for i in (1, 2, 3))
    assert final < start - 20.0  # it moved well towards the target
    assert clearance > 0.0       # the hard constraint was never violated
    assert "hard constraint violated: no" in summary.group(0)
    assert (out / "custom_system_by_hand.csv").is_file()
    assert (out / "custom_system_by_hand.json").is_file()


def check_example1(stdout: str, out: Path) -> None:
    runs = re.findall(rf"^(nominal|robust)\s+e=({NUMBER}).*min_clearance=({NUMBER}) m", stdout,
                      re.M)
    assert [(c, float(e)) for c, e, _ in runs] == [("nominal", 0.0), ("nominal", 1.5),
                                                   ("robust", 1.5)]
    perfect, nominal, robust = (float(r[2]) for r in runs)
    assert perfect > 0.0   # perfect observations: outside the obstacle
    assert nominal < 0.0   # e = 1.5 m: the nominal controller enters it
    assert robust > 0.0    # the robust one does not
    assert (out / "example1_s1.png").is_file() and (out / "example1_s2.png").is_file()


def check_asteroid(stdout: str, out: Path) -> None:
    assert "default ellipsoid" in stdout  # no shape model needed
    runs = re.findall(rf"^(nominal|robust)\s+e=({NUMBER}) m\s+status=(\w+)\s+"
                      rf"min_clearance=({NUMBER}) m", stdout, re.M)
    assert [(c, float(e)) for c, e, _, _ in runs] == [("nominal", 0.0), ("nominal", 4.0),
                                                      ("robust", 4.0)]
    for _, _, status, clearance in runs:  # 4 cycles: still far above the boulder
        assert status == "completed" and float(clearance) > 0.0
    assert (out / "asteroid_example.png").is_file()


def check_bench(stdout: str, out: Path) -> None:
    rows = table_rows(stdout)
    cells = {(r["family"], r["formulation"]): r for r in rows}
    expected = {(fam, f) for fam in ("example1", "asteroid")
                for f in (*formulations_tagged("exact"), *formulations_tagged("conic"))}
    assert set(cells) == expected
    for (_, f), row in cells.items():
        assert float(row["wall_median_s"]) > 0.0
        if f != "sampling":
            assert float(row["overhead_ratio"]) > 0.0
    for name in ("bench.json", "bench.md", "bench_growth.png"):
        assert (out / name).is_file()


def check_campaign(stdout: str, out: Path) -> None:
    rows = table_rows(stdout)
    runs = {c: sum(int(r["runs"]) for r in rows if r["controller"] == c)
            for c in ("nominal", "robust")}
    assert runs == {"nominal": 2, "robust": 2}
    assert all(int(r["collisions"]) == 0 for r in rows if r["controller"] == "robust")
    assert len(list((out / "runs").glob("example1-*.json"))) == 2
    assert (out / "campaign.json").is_file() and (out / "campaign.md").is_file()


def check_validate(stdout: str, out: Path) -> None:
    rows = table_rows(stdout)
    assert [r["formulation"] for r in rows] == list(formulations_tagged("conic"))
    for r in rows:
        # random, Example 1, landing, model error, squashed probes
        assert int(r["instances"]) == 3 + 2 + 1 + 2 + 2
        assert float(r["conservative_fraction"]) == 1.0
        assert int(r["unsafe_count"]) == 0
    for name in ("validation.json", "validation.md", "validation.png"):
        assert (out / name).is_file()


def check_unicycle(stdout: str, out: Path) -> None:
    runs = re.findall(rf"^robust memory=(on|off)\s+collided=(yes|no) clearance=({NUMBER}) m "
                      rf"axle_clearance=({NUMBER}) m final_distance=({NUMBER}) m .* "
                      rf"audit=({NUMBER})", stdout, re.M)
    assert [r[0] for r in runs] == ["on", "off"], stdout
    for _, collided, clearance, axle, final, audit in runs:
        assert collided == "no" and float(clearance) > 0.0 and float(axle) > 0.0
        assert float(final) < 40.0 and float(audit) == 1.0
    assert len(list((out / "runs").glob("unicycle_e0.6_*.json"))) == 2


def check_ornik_cases(stdout: str, out: Path) -> None:
    rows = table_rows(stdout)
    assert [(r["case"], r["controller"]) for r in rows] == [
        (c, k) for c in ("vanderpol", "aircraft") for k in ("reference", "nominal", "robust")]
    for r in rows:
        crashed = r["collided"] == "yes"
        assert crashed == (r["controller"] == "nominal"), r  # only the nominal runs crash
        assert (float(r["min_clearance"]) < 0.0) == crashed
        if r["controller"] == "robust":  # (the smoke size stops the references early)
            assert r["reached"] == "yes", r
    assert len(list((out / "runs").glob("*.json"))) == 6


def check_quadrotor(stdout: str, out: Path) -> None:
    rows = table_rows(stdout)
    assert [r["controller"] for r in rows] == ["reference", "nominal", "robust"], stdout
    for r in rows:
        hit = r["ceiling_hit"] == "yes"
        assert hit == (r["controller"] == "nominal"), r  # only the nominal run hits it
        assert (float(r["max_altitude_m"]) >= 8.5) == hit
        assert float(r["max_abs_roll_rad"]) < 0.3, r  # level, within the roll limit
        assert (r["collided"] == "yes") == hit
    assert float(rows[1]["max_altitude_m"]) > 8.6  # held about 8 + E = 9 m
    assert len(list((out / "runs").glob("quadrotor_*.json"))) == 3


def check_output_map(stdout: str, out: Path) -> None:
    lines = stdout.splitlines()
    assert float(lines[0].split("=")[-1]) < 1e-6  # the Jacobian is h's derivative
    runs = {ln.split()[0]: dict(kv.split("=") for kv in ln.split()[1:] if "=" in kv)
            for ln in lines[1:]}
    assert sorted(runs) == ["nominal", "robust"]
    robust = runs["robust"]
    assert robust["collided"] == "False" and float(robust["min_clearance"]) > 0.0
    assert robust["errors_in_set"] == "12/12"  # the certified output set held every cycle
    assert float(runs["nominal"]["final_distance"]) < 0.5  # (the nominal one is not judged)


# example file -> (arguments before OUT, check of the printed output)
CASES: dict[str, tuple[list[str], Callable[[str, Path], None]]] = {
    "asteroid_landing.py": ([], check_asteroid),
    "benchmark_solvers.py": ([], check_bench),
    "campaign.py": (["2"], check_campaign),
    "custom_system.py": ([], check_custom_system),
    "custom_system_by_hand.py": ([], check_custom_system_by_hand),
    "example1.py": ([], check_example1),
    "ornik_cases.py": (["1.0"], check_ornik_cases),
    "output_map.py": ([], check_output_map),
    "python_control_system.py": ([], check_python_control),
    "quadrotor_ceiling.py": (["1.0"], check_quadrotor),
    "unicycle_memory.py": (["0.6"], check_unicycle),
    "validate_exact_vs_convex.py": (["3"], check_validate),
}


def test_every_example_has_a_case() -> None:
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(CASES)


#: examples that need an optional extra: marked ``extras`` (without it they print why they skip)
NEEDS_EXTRA = {"python_control_system.py"}
_RUNS: dict[str, tuple[subprocess.CompletedProcess[str], Path]] = {}


def run_example(name: str, factory: pytest.TempPathFactory) -> tuple[
        subprocess.CompletedProcess[str], Path]:
    """Run ``examples/name`` at its smoke size (once per session: the runs are seeded)."""
    if name not in _RUNS:
        args, _ = CASES[name]
        tmp = factory.mktemp(name.removesuffix(".py"))
        out = tmp / "out"
        proc = subprocess.run(
            [sys.executable, str(EXAMPLES / name), *args, str(out)],
            env={**os.environ, "ROBUST_MYOPIC_EXAMPLE_SMOKE": "1", "MPLBACKEND": "Agg"},
            cwd=tmp, capture_output=True, text=True, timeout=TIMEOUT_S, check=False,
        )
        _RUNS[name] = (proc, out)
    return _RUNS[name]


@pytest.mark.parametrize("path", [
    pytest.param(p, marks=pytest.mark.extras) if p.name in NEEDS_EXTRA else p
    for p in sorted(EXAMPLES.glob("*.py"))], ids=lambda p: p.name)
def test_example_runs(path: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    _, check = CASES[path.name]
    doc = path.read_text(encoding="utf-8")
    assert "Run:" in doc and "What it should show:" in doc and "ROBUST_MYOPIC_EXAMPLE_SMOKE" in doc
    proc, out = run_example(path.name, tmp_path_factory)
    assert proc.returncode == 0, f"stdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    check(proc.stdout, out)


def test_the_hovercraft_examples_agree(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The same system three ways — by hand (its own solve_ivp loop), as a ControlAffineSystem
    and (with the [control] extra) as a python-control nlsys — with the same seeded noise:
    the same inputs and true distances, cycle by cycle, to the printed precision."""
    names = ["custom_system_by_hand.py", "custom_system.py"]
    if importlib.util.find_spec("control") is not None:
        names.append("python_control_system.py")
    runs = [cycle_lines(run_example(name, tmp_path_factory)[0].stdout) for name in names]
    reference = runs[0]
    assert len(reference) == 10
    for other in runs[1:]:
        assert len(other) == len(reference)
        for a, b in zip(reference, other, strict=True):
            assert a[0] == b[0] and a[3] == b[3]
            np.testing.assert_allclose(b[1:3], a[1:3], atol=0.0015)
            np.testing.assert_allclose(b[4:], a[4:], atol=0.015)


def test_the_python_control_example_says_how_to_install_the_extra(tmp_path: Path) -> None:
    """Without python-control (its absence simulated) the example skips with the command."""
    code = ("import runpy, sys; sys.modules['control'] = None; "
            f"sys.argv = ['python_control_system.py', {str(tmp_path / 'out')!r}]; "
            f"runpy.run_path({str(EXAMPLES / 'python_control_system.py')!r}, "
            "run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=TIMEOUT_S, check=False)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ("skipped: this example needs python-control, the optional [control] "
                           "extra: python -m pip install -e '.[control]'\n")
    assert not (tmp_path / "out").exists()
