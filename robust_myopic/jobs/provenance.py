"""Where a job's numbers come from: the commit, the machine and the command line.

Every output file a job writes (``summary.json``, ``validation.json``, ``bench.json``,
``campaign.json``, ``export.json``, ``compare.json``) carries a ``provenance`` block, and every
Markdown table it writes (``summary.md``, ``validation.md``, ...) is headed by the same facts —
the results pages of the documentation are those files (:mod:`robust_myopic.studies.refresh`).
"""

from __future__ import annotations

import shlex
import subprocess
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

__all__ = ["command_line", "git_commit", "page_header", "provenance"]

#: The running command line and its start (``time.perf_counter()``), set by :func:`command_line`.
_RUNNING: ContextVar[tuple[str, float] | None] = ContextVar("robust_myopic_command",
                                                            default=None)


@contextmanager
def command_line(argv: Sequence[str]) -> Iterator[str]:
    """Record ``robust-myopic ARGV`` as the command of the jobs run inside the block.

    Parameters
    ----------
    argv : sequence of str
        The arguments after the program name, as the command line gave them.

    Yields
    ------
    str
        The command line, quoted as a shell would need it.
    """
    text = "robust-myopic " + shlex.join(str(a) for a in argv)
    token = _RUNNING.set((text, time.perf_counter()))
    try:
        yield text
    finally:
        _RUNNING.reset(token)


def git_commit(path: Path | None = None) -> dict[str, Any]:
    """The git commit of the checkout holding ``path`` (default: this package).

    Returns
    -------
    dict
        ``{"commit": hex or None, "dirty": bool or None}``; both None when the package is not
        in a git checkout of this package (an installed wheel) or git is absent. ``dirty`` is
        True when a tracked file other than the results pages (``docs/results/``) differs from
        the commit.
    """
    package = Path(__file__).resolve().parents[1]
    where = Path(path) if path is not None else package

    def git(folder: Path, *args: str) -> str:
        return subprocess.run(["git", "-C", str(folder), *args], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()

    try:
        top = Path(git(where, "rev-parse", "--show-toplevel"))
        if path is None and (top / "robust_myopic").resolve() != package:
            return {"commit": None, "dirty": None}  # installed inside someone else's repository
        head = git(top, "rev-parse", "HEAD")
        # the results pages a refresh rewrites do not make the code's checkout dirty
        status = git(top, "status", "--porcelain", "--untracked-files=no", "--", ".",
                     ":(exclude)docs/results")
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": head or None, "dirty": bool(status)}


def provenance() -> dict[str, Any]:
    """The ``provenance`` block of a job's output file.

    Returns
    -------
    dict
        ``commit`` and ``dirty`` (:func:`git_commit`), ``command_line`` (None when the job was
        called from Python rather than the CLI), ``machine`` (CPU, cores, platform and library
        versions), ``written_utc`` (ISO 8601) and ``elapsed_s`` (seconds since the command
        started; None from Python).
    """
    from ..studies.bench import machine_info

    running = _RUNNING.get()
    return {
        **git_commit(),
        "command_line": None if running is None else running[0],
        "machine": machine_info(),
        "written_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "elapsed_s": None if running is None else round(time.perf_counter() - running[1], 1),
    }


def page_header(block: dict[str, Any], note: str | None = None) -> str:
    """The Markdown head of a results table: the command, then commit, machine and time.

    Parameters
    ----------
    block : dict
        A :func:`provenance` block.
    note : str, optional
        One more line (e.g. how many campaign runs were resumed from disk).

    Returns
    -------
    str
        A level-2 heading (the command line) and a two-column table.
    """
    command = block.get("command_line")
    title = f"`{command}`" if command else "A Python call (no command line)"
    commit = block.get("commit")
    state = ("" if block.get("dirty") is None else
             " (with uncommitted changes)" if block["dirty"] else " (work tree clean)")
    machine = block.get("machine", {})
    libraries = ", ".join(f"{k} {machine[k]}" for k in ("python", "numpy", "scipy", "cvxpy",
                                                         "clarabel") if k in machine)
    elapsed = block.get("elapsed_s")
    took = "" if elapsed is None else f", {elapsed:g} s after the command started"
    rows = [
        ("commit", f"`{commit}`{state}" if commit else "not a git checkout"),
        ("machine", f"{machine.get('cpu', '?')}, {machine.get('cores', '?')} cores; "
                    f"{machine.get('platform', '?')}"),
        ("libraries", libraries or "?"),
        ("written", f"{block.get('written_utc', '?')}{took}"),
    ]
    if note:
        rows.append(("note", note))
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    return f"## {title}\n\n| | |\n| --- | --- |\n{table}\n"
