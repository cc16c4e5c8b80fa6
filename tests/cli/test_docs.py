"""The front door stays true: the README is short and names no commit, the newcomer's path runs
as written, the docs' code blocks run, the API reference lists every public name, and the
results pages are the study commands' own well-formed output."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import robust_myopic
from robust_myopic.cli import main
from robust_myopic.errors import InvalidParameterError
from robust_myopic.jobs.provenance import command_line, git_commit, page_header, provenance
from robust_myopic.studies.refresh import PAGES, check_page, refresh

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
#: A commit hash as prose would quote one: 7-40 hex digits holding a letter and a digit.
HASH = re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b")


def _blocks(text: str, language: str) -> list[tuple[str, str | None]]:
    """``(code, reason)`` of each fenced block in ``language``; ``reason`` is the text of a
    ``% not run: REASON`` line right before the block (None: the block is run)."""
    found = []
    for match in re.finditer(rf"(?m)^```{language}\n(.*?)^```", text, re.S):
        before = text[:match.start()].rstrip("\n").splitlines()
        last = before[-1] if before else ""
        reason = last.split("% not run:", 1)[1].strip() if last.startswith("% not run:") else None
        found.append((match.group(1), reason))
    return found


def _prose(text: str) -> str:
    """``text`` without fenced blocks, inline code and link targets."""
    text = re.sub(r"(?ms)^```.*?^```", "", text)
    text = re.sub(r"`[^`]*`", "", text)
    return re.sub(r"\]\([^)]*\)", "]", text)


def test_the_readme_is_short_names_no_commit_and_its_links_resolve():
    text = (ROOT / "README.md").read_text()
    assert text.count("\n") <= 250
    assert HASH.findall(_prose(text)) == []
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text):
        if "://" not in target:
            assert (ROOT / target).exists(), target


def test_the_readme_states_its_two_commands_as_ci_runs_them():
    text = (ROOT / "README.md").read_text()
    commands = [code.strip() for code, _ in _blocks(text, "bash")]
    assert 'python -m pip install -e ".[test]" && robust-myopic demo' in commands
    assert 'python -m pip install -e ".[test]" && python -m pytest' in commands
    assert 'python -m pip install -e ".[test]" && python -m pytest' in (
        ROOT / ".ci" / "run").read_text()


def test_the_api_reference_lists_every_public_name():
    text = (DOCS / "api.md").read_text()
    listed = re.findall(r"(?m)^   (\w+)$", text)
    assert len(listed) == len(set(listed))
    assert set(listed) == set(robust_myopic.__all__) - {"__version__"}
    assert "`robust_myopic.__version__`" in text


def _toctree(page: Path) -> list[Path]:
    entries = []
    for block in re.findall(r"(?ms)^```\{toctree\}\n(.*?)^```", page.read_text()):
        entries += [page.parent / f"{line.strip()}.md" for line in block.splitlines()
                    if line.strip() and not line.startswith(":")]
    return entries


def test_every_page_is_in_a_toctree_and_every_derivation_has_its_theory_page():
    listed = {DOCS / "index.md"}
    todo = [DOCS / "index.md"]
    while todo:
        for entry in _toctree(todo.pop()):
            assert entry.is_file(), entry
            if entry not in listed:
                listed.add(entry)
                todo.append(entry)
    pages = {p for p in DOCS.rglob("*.md") if not {"_build", "generated"} & set(p.parts)}
    assert pages == listed, sorted(str(p) for p in pages ^ listed)
    for derivation in (ROOT / "formulations").glob("*.md"):
        include = (DOCS / "theory" / derivation.name).read_text()
        assert f"../../formulations/{derivation.name}" in include


def _run_blocks(page: Path, tmp_path: Path) -> str:
    """Run the page's Python blocks (those not marked ``% not run``) in order, in a fresh
    interpreter whose working folder is ``tmp_path``; returns what they printed."""
    blocks = _blocks(page.read_text(), "python")
    program = "\n".join(code for code, reason in blocks if reason is None)
    done = subprocess.run([sys.executable, "-c", program], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


GUIDE_PAGES = sorted([*(DOCS / "guide").glob("*.md"), *(DOCS / "recipes").glob("*.md")])
#: The pages with at least one block that runs (the others hold fragments, each saying why).
RUNNABLE = [p for p in GUIDE_PAGES
            if any(reason is None for _, reason in _blocks(p.read_text(), "python"))]


def test_every_python_block_is_valid_and_one_not_run_says_why():
    assert len(RUNNABLE) >= 5
    for page in GUIDE_PAGES:
        for code, reason in _blocks(page.read_text(), "python"):
            compile(code, str(page), "exec")
            assert reason is None or len(reason) > 10, f"{page.name}: say why it is not run"


@pytest.mark.parametrize("page", RUNNABLE, ids=lambda p: p.stem)
def test_the_pages_python_blocks_run_as_written(page, tmp_path):
    _run_blocks(page, tmp_path)


def test_getting_started_runs_as_written(tmp_path, monkeypatch, capsys):
    """The newcomer's page: its install line is the README's, every ``robust-myopic`` command
    in it runs and writes what the page says, and its Python block's run is safe on the true
    path (checked here against the half-disk itself) with the errors inside the set."""
    text = (DOCS / "getting-started.md").read_text()
    monkeypatch.chdir(tmp_path)
    lines = [line for code, _ in _blocks(text, "bash") for line in code.splitlines()]
    assert lines[0] == 'python -m pip install -e ".[test]"'
    commands = [shlex.split(line)[1:] for line in lines[1:]]
    assert commands and all(line.startswith("robust-myopic ") for line in lines[1:])
    for args in commands:
        assert main(args) == 0, args
        out = tmp_path / args[args.index("--out") + 1]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["provenance"]["command_line"] == "robust-myopic " + shlex.join(args)
        assert (out / "summary.md").read_text().startswith(
            f"## `robust-myopic {shlex.join(args)}`")
    assert (tmp_path / "results/demo/example1/example1_s2.png").is_file()
    capsys.readouterr()
    (code, reason), = _blocks(text, "python")
    assert reason is None
    namespace: dict = {}
    exec(compile(code, "getting-started.md", "exec"), namespace)
    record, obstacle = namespace["record"], namespace["obstacle"]
    rel = record.positions - obstacle.center
    inside = (np.linalg.norm(rel, axis=1) < obstacle.radius) & (rel @ obstacle.normal > 0)
    assert not inside.any()
    collided, covered, distance = capsys.readouterr().out.split()
    assert (collided, covered) == ("False", "True")
    assert float(distance) == round(float(np.linalg.norm(record.positions[-1])), 2)


def test_the_provenance_names_the_checkout_the_command_and_the_machine(tmp_path):
    block = provenance()
    assert block["command_line"] is None and block["elapsed_s"] is None
    with command_line(["example1", "--errors", "1.5"]) as text:
        inside = provenance()
    assert text == inside["command_line"] == "robust-myopic example1 --errors 1.5"
    assert inside["elapsed_s"] >= 0 and inside["machine"]["cores"] >= 1
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode == 0:  # a git checkout (CI's fresh clone is one)
        assert block["commit"] == head.stdout.strip()
    assert git_commit(tmp_path) == {"commit": None, "dirty": None}  # not a repository
    header = page_header(inside, note="3 of 5 runs were read from disk")
    for row in ("commit", "machine", "libraries", "written", "note"):
        assert f"\n| {row} | " in header
    assert header.startswith("## `robust-myopic example1 --errors 1.5`\n")


def test_the_committed_results_pages_are_the_commands_own_and_well_formed():
    listed = {p.stem for p in _toctree(DOCS / "results" / "index.md")}
    assert listed == {page.name for page in PAGES}
    for page in PAGES:
        text = (DOCS / "results" / f"{page.name}.md").read_text()
        assert check_page(text, page) == [], page.name


def test_a_quick_refresh_writes_well_formed_pages_and_the_check_can_fail(tmp_path):
    times = refresh(["example1"], quick=True, pages=tmp_path / "pages", work=tmp_path / "work")
    assert set(times) == {"example1"}
    page = next(p for p in PAGES if p.name == "example1")
    text = (tmp_path / "pages" / "example1.md").read_text()
    assert check_page(text, page, quick=True) == []
    assert "\n| controller | formulation | error | delta | collided |" in text  # the job's table
    broken = text.replace("\n| machine | ", "\n| host | ")
    assert any("'machine'" in p for p in check_page(broken, page, quick=True))
    assert any("sections" in p for p in check_page(text + text.split("\n\n", 3)[3], page,
                                                         quick=True))
    with pytest.raises(InvalidParameterError, match="unknown results page"):
        refresh(["no-such-page"], quick=True, pages=tmp_path)


def test_a_resumed_refresh_keeps_what_the_same_command_wrote(tmp_path, monkeypatch, capsys):
    """``resume`` keeps an output whose provenance names the same command on a clean checkout,
    and runs the command again when the checkout was dirty."""
    import robust_myopic.jobs.provenance as prov

    monkeypatch.setattr(prov, "git_commit", lambda path=None: {"commit": "abc", "dirty": False})
    kwargs = {"quick": True, "pages": tmp_path / "pages", "work": tmp_path / "work"}
    refresh(["example1"], **kwargs)
    first = (tmp_path / "pages" / "example1.md").read_text()
    capsys.readouterr()
    refresh(["example1"], resume=True, **kwargs)
    assert "refresh: kept" in capsys.readouterr().out
    again = (tmp_path / "pages" / "example1.md").read_text()
    assert again.split("\n## ", 1)[1] == first.split("\n## ", 1)[1]  # the same section
    monkeypatch.setattr(prov, "git_commit", lambda path=None: {"commit": "abc", "dirty": True})
    refresh(["example1"], **kwargs)  # written from a dirty checkout ...
    capsys.readouterr()
    refresh(["example1"], resume=True, **kwargs)  # ... is run again
    assert "refresh: kept" not in capsys.readouterr().out


def test_every_refresh_command_is_one_the_cli_accepts(tmp_path):
    """Each page's full and quick commands parse as the CLI would take them (a refused
    argument would stop a two-hour refresh at its last page)."""
    from robust_myopic.cli import build_parser
    from robust_myopic.studies.refresh import _argv

    for page in PAGES:
        for command in (*page.full, *page.quick):
            args = _argv(command, tmp_path, tmp_path / "out")
            parsed = build_parser().parse_args(args)
            assert parsed.command == command.argv[0]
