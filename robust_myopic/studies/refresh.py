"""Regenerate the documentation's results pages (``docs/results/*.md``) with one command.

Each page is the Markdown file its study commands write themselves (``validation.md``,
``summary.md``, ``campaign.md``, ``bench.md``, ``export.md``, ``compare.md``: each headed by the
command line, the commit, the machine and the time, :mod:`robust_myopic.jobs.provenance`),
concatenated under the page's title. Nothing on a page is typed by hand::

    python -m robust_myopic.studies.refresh                 # every page, full size
    python -m robust_myopic.studies.refresh --only bennu    # one page
    python -m robust_myopic.studies.refresh --quick         # CI: small runs, structure only
    python -m robust_myopic.studies.refresh --resume        # go on after an interruption

``--quick`` runs small versions of the same commands, writes the pages into a temporary folder
(never over ``docs/results``) and checks their structure (:func:`check_page`), not their
numbers. A command whose optional extra or data file is absent is not run; its section says so.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shlex
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import atomic_write_bytes
from ..errors import InvalidParameterError

__all__ = ["PAGES", "Command", "Page", "check_page", "main", "refresh"]

#: The repository's root (the pages are ``ROOT/docs/results``).
ROOT = Path(__file__).resolve().parents[2]
#: The Nolan 2013 Bennu radar shape model (development and CI only; never copied).
NOLAN = ROOT.parent / "shared" / "data" / "bennu" / "bennu_nolan2013_km.obj"
#: The rows every section's head has (:func:`robust_myopic.jobs.provenance.page_header`).
HEAD_ROWS = ("commit", "machine", "libraries", "written")


@dataclass(frozen=True)
class Command:
    """One study command of a page: its arguments, the Markdown file it writes, what it needs.

    ``{work}`` in an argument is the refresh's work folder and ``{nolan}`` the Nolan shape
    model; without ``--out`` in ``argv`` the command writes into a folder of its own.
    """

    argv: tuple[str, ...]
    writes: str
    modules: tuple[str, ...] = ()
    nolan: bool = False


@dataclass(frozen=True)
class Page:
    """A results page: its file name, title, what it shows, and its full and quick commands."""

    name: str
    title: str
    intro: str
    full: tuple[Command, ...]
    quick: tuple[Command, ...]


_CODEGEN = ("cvxpygen", "qocogen")
_COMPARE = ("do_mpc", "casadi")
_QUICK_VALIDATE = ("validate", "--instances", "3", "--example1-errors", "1.5",
                   "--example1-cycles", "2", "--landing-errors", "--landing-instances", "0",
                   "--model-error-instances", "1", "--squashed-instances", "1")

PAGES: tuple[Page, ...] = (
    Page("validation", "Validation: every formulation against the exact reference",
         "`robust-myopic validate`: random instances, Example 1 cycles, landings, model-error "
         "and squashed-probe problems; each formulation's certified value against the exact "
         "worst case (gap, conservative, unsafe).",
         (Command(("validate", "--instances", "200", "--seed", "0"), "validation.md"),
          Command(("validate", "--instances", "200", "--seed", "7"), "validation.md")),
         (Command(_QUICK_VALIDATE, "validation.md"),)),
    Page("example1", "Example 1 (the paper's Fig. s1 and s2)",
         "`robust-myopic example1`: perfect observations, then nominal and robust control under "
         "constant errors e on x2 with Δ = 1.5 e (the paper's setting).",
         (Command(("example1", "--errors", "0.5", "1", "1.5", "2", "2.5"), "summary.md"),),
         (Command(("example1", "--errors", "1.5"), "summary.md"),)),
    Page("bennu", "Bennu landings at the site",
         "`robust-myopic asteroid`: perfect, nominal and robust landings under a constant "
         "error e on z (Δ = 2 e by default) on the package's generated Bennu-sized body and, "
         "when the file is present, on the Nolan 2013 radar shape model (polyhedral gravity).",
         (Command(("asteroid",), "summary.md"),
          Command(("asteroid", "--shape", "{nolan}", "--shape-units", "km"), "summary.md",
                  nolan=True)),
         (Command(("asteroid", "--errors", "4"), "summary.md"),)),
    Page("scenarios", "The shipped scenarios",
         "`robust-myopic scenario NAME`: the unicycle reach-avoid scene, the cases of Ornik, "
         "Israel & Topcu (Van der Pol, the damaged aircraft) and DaTaControl's planar "
         "quadrotor, each with its own error models.",
         tuple(Command(("scenario", n), "summary.md")
               for n in ("unicycle", "vanderpol", "aircraft", "quadrotor")),
         tuple(Command(("scenario", n, "--errors", "0.6", "--cycles", "3"), "summary.md")
               for n in ("unicycle", "quadrotor"))),
    Page("compare", "Side by side with robust NMPC",
         "`robust-myopic compare`: do-mpc's robust multi-stage NMPC, given the true model, "
         "against robust-myopic learning on the fly, under the same observation errors.",
         (Command(("compare",), "compare.md", _COMPARE),),
         (Command(("compare", "--quick"), "compare.md", _COMPARE),)),
    Page("campaigns", "Campaigns",
         "`robust-myopic campaign`: the 10 000-run Example 1 campaign (nominal and robust, "
         "four error models) and the 1000-draw Bennu campaign (robust, memory). A folder that "
         "already holds a campaign's run files is resumed: only missing runs are run, and the "
         "section's note says how many were read from disk.",
         (Command(("campaign", "--scenario", "example1", "--runs", "10000", "--formulation",
                   "box-socp", "--workers", "2"), "campaign.md"),
          Command(("campaign", "--scenario", "asteroid", "--runs", "1000", "--formulation",
                   "box-socp", "--memory", "--controllers", "robust", "--workers", "2"),
                  "campaign.md")),
         (Command(("campaign", "--scenario", "example1", "--runs", "2", "--cycles", "3",
                   "--executor", "serial"), "campaign.md"),)),
    Page("benchmarks", "Benchmarks",
         "`robust-myopic bench`: decision time of every formulation against the Clarabel "
         "floor on Example 1, the asteroid, the guarded landing and the Nolan mesh; growth "
         "with the problem size; the polyhedral-gravity truth.",
         (Command(("bench",), "bench.md"),),
         (Command(("bench", "--quick"), "bench.md"),)),
    Page("codegen", "Generated C solver",
         "`robust-myopic export` (cvxpygen + qocogen) for Example 1 and a landing, then the "
         "generated solver against Clarabel on every cycle of a robust run "
         "(`bench --only-codegen`). Needs the `[codegen]` extra, a C compiler and cmake.",
         (Command(("export", "--scenario", "example1", "--formulation", "box-socp",
                   "--out", "{work}/exports/example1"),
                  "export.md", _CODEGEN),
          Command(("export", "--scenario", "asteroid", "--formulation", "box-socp",
                   "--out", "{work}/exports/asteroid"),
                  "export.md", _CODEGEN),
          Command(("bench", "--only-codegen", "--codegen", "{work}/exports"), "bench.md",
                  _CODEGEN)),
         (Command(("export", "--scenario", "example1", "--formulation", "box-socp",
                   "--out", "{work}/exports/example1"), "export.md", _CODEGEN),)),
)


def _missing(command: Command) -> str | None:
    """Why ``command`` cannot run here (None when it can)."""
    absent = [m for m in command.modules if importlib.util.find_spec(m) is None]
    if absent:
        return f"needs {', '.join(absent)} (an optional extra), absent here"
    if command.nolan and not NOLAN.is_file():
        return f"needs the Nolan 2013 shape model at {NOLAN}, absent here"
    return None


def _argv(command: Command, work: Path, out: Path) -> list[str]:
    nolan = os.path.relpath(NOLAN) if NOLAN.is_file() else str(NOLAN)
    args = [a.replace("{work}", str(work)).replace("{nolan}", nolan) for a in command.argv]
    return args if "--out" in args else [*args, "--out", str(out)]


def _provenance(out: Path, command: Command) -> dict[str, Any]:
    """The ``provenance`` block of the JSON file beside what ``command`` wrote in ``out``
    (empty when there is none)."""
    try:
        written = json.loads((out / command.writes).with_suffix(".json").read_text())
    except (OSError, ValueError):
        return {}
    block = written.get("provenance") if isinstance(written, dict) else None
    return block if isinstance(block, dict) else {}


def _finished(out: Path, command: Command, args: Sequence[str]) -> bool:
    """Whether ``out`` already holds what ``args`` writes, from a clean checkout: its JSON's
    provenance names the same command line and no uncommitted change."""
    block = _provenance(out, command)
    return (block.get("command_line") == "robust-myopic " + shlex.join(args)
            and block.get("dirty") is False and (out / command.writes).is_file())


def _elapsed(out: Path, command: Command, measured: float) -> float:
    """The seconds the command took by its own provenance (``measured`` when it has none)."""
    elapsed = _provenance(out, command).get("elapsed_s")
    return float(elapsed) if isinstance(elapsed, (int, float)) else measured


def _run(page: Page, commands: Sequence[Command], work: Path,
         resume: bool = False) -> tuple[str, float]:
    """Run ``commands`` (each into its own folder; with ``resume`` a command whose output is
    already there is not run again); the page's text and the seconds taken."""
    from ..cli import main as cli_main

    sections = []
    took = 0.0
    for i, command in enumerate(commands, 1):
        why = _missing(command)
        if why is not None:
            sections.append(f"## `robust-myopic {' '.join(command.argv)}`\n\nNot run: {why}.\n")
            continue
        args = _argv(command, work, work / page.name / str(i))
        out = Path(args[args.index("--out") + 1])
        started = time.perf_counter()
        if resume and _finished(out, command, args):
            print(f"refresh: kept {out / command.writes} (written by the same command)")
        else:
            try:
                code = cli_main(args)
            except SystemExit as exc:  # argparse refused the arguments
                code = exc.code if isinstance(exc.code, int) else 2
            if code != 0:
                raise RuntimeError(f"refresh {page.name}: `robust-myopic {' '.join(args)}` "
                                   f"failed (exit code {code})")
        sections.append((out / command.writes).read_text())
        took += _elapsed(out, command, time.perf_counter() - started)
    text = (f"# {page.title}\n\n{page.intro}\n\nRegenerate this page with "
            f"`python -m robust_myopic.studies.refresh --only {page.name}`; its commands took "
            f"{took:.0f} s when they were run.\n\n" + "\n".join(sections))
    return text, took


def check_page(text: str, page: Page, quick: bool = False) -> list[str]:
    """The structural problems of a results page (empty when it is well formed).

    A page is its title, then one section per command: a heading naming the command (or a
    "Not run" line), the head rows (commit, machine, libraries, written) and a Markdown table.
    """
    problems = []
    if not text.startswith(f"# {page.title}\n"):
        problems.append(f"{page.name}: the page does not start with '# {page.title}'")
    sections = text.split("\n## ")[1:]
    commands = page.quick if quick else page.full
    if len(sections) != len(commands):
        problems.append(f"{page.name}: {len(sections)} sections for {len(commands)} commands")
    for section in sections:
        name = section.splitlines()[0]
        if "Not run:" in section:
            continue
        if not name.startswith("`robust-myopic "):
            problems.append(f"{page.name}: section {name!r} does not name its command")
        for row in HEAD_ROWS:
            if f"\n| {row} | " not in section:
                problems.append(f"{page.name}: section {name!r} has no {row!r} row")
        tables = [line for line in section.splitlines() if line.startswith("|-")]
        if not tables:
            problems.append(f"{page.name}: section {name!r} has no results table")
    return problems


def refresh(names: Sequence[str] | None = None, *, quick: bool = False,
            pages: Path | None = None, work: Path | None = None,
            resume: bool = False) -> dict[str, float]:
    """Regenerate results pages; returns the seconds each took.

    Parameters
    ----------
    names : sequence of str, optional
        Pages to regenerate (default all of :data:`PAGES`).
    quick : bool
        Small runs, pages written to ``pages`` (default a temporary folder), structure checked.
    pages : Path, optional
        Where the pages go (default ``docs/results`` of the repository; quick: a temporary
        folder).
    work : Path, optional
        The commands' output folders (default ``./results/refresh``; campaigns resume there).
    resume : bool
        Keep a command's output already in its folder when its provenance names the same
        command line and a clean checkout (an interrupted refresh goes on where it stopped;
        the page's section still names the commit that wrote it).

    Raises
    ------
    InvalidParameterError
        An unknown page name.
    RuntimeError
        A command failed, or a page is not well formed (:func:`check_page`).
    """
    known = {p.name: p for p in PAGES}
    chosen = list(names or known)
    unknown = [n for n in chosen if n not in known]
    if unknown:
        raise InvalidParameterError(f"unknown results page(s) {unknown}; pages are "
                                    f"{list(known)} (e.g. --only validation)")
    work = Path(work) if work is not None else Path("results") / "refresh"
    target = Path(pages) if pages is not None else (
        Path(tempfile.mkdtemp(prefix="results-pages-")) if quick else ROOT / "docs" / "results")
    times: dict[str, float] = {}
    for name in chosen:
        page = known[name]
        commands = page.quick if quick else page.full
        text, times[name] = _run(page, commands, work / ("quick" if quick else "full"), resume)
        problems = check_page(text, page, quick)
        if problems:
            raise RuntimeError("; ".join(problems))
        atomic_write_bytes(target / f"{name}.md", text.encode())
        print(f"refresh: wrote {target / (name + '.md')} (its commands: {times[name]:.0f} s)")
    print(f"refresh: {len(times)} pages in {sum(times.values()):.0f} s")
    return times


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m robust_myopic.studies.refresh``; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m robust_myopic.studies.refresh",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help=f"pages to regenerate: {[p.name for p in PAGES]}")
    parser.add_argument("--quick", action="store_true",
                        help="small runs into a temporary folder; checks structure only")
    parser.add_argument("--pages", type=Path, help="where the pages go (default docs/results)")
    parser.add_argument("--work", type=Path, help="the commands' output folders "
                        "(default ./results/refresh)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the outputs a previous refresh wrote with the same command "
                        "lines on a clean checkout")
    args = parser.parse_args(argv)
    try:
        refresh(args.only, quick=args.quick, pages=args.pages, work=args.work,
                resume=args.resume)
    except (InvalidParameterError, RuntimeError) as exc:
        print(f"refresh: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
