"""Atomic writes honour the user's umask and never leave partial files."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from robust_myopic._io import atomic_write_bytes, atomic_write_json, atomic_write_npz


@pytest.fixture
def umask():
    """Set a umask for one test and restore the previous one."""
    previous = os.umask(0o022)
    os.umask(previous)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(previous)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077, 0o027])
def test_written_files_get_the_mode_the_umask_gives_a_new_file(tmp_path, umask, mask):
    umask(mask)
    expected = 0o666 & ~mask
    # the reference: a file created the ordinary way under the same umask
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert mode(plain) == expected
    written = [
        atomic_write_bytes(tmp_path / "a.bin", b"data"),
        atomic_write_json(tmp_path / "sub" / "b.json", {"x": np.float64(1.5)}),
        atomic_write_npz(tmp_path / "c.npz", {"a": np.arange(3)}),
    ]
    for path in written:
        assert mode(path) == expected, (path, oct(mode(path)))
    # an existing file is replaced, again with the umask's mode
    os.chmod(written[0], 0o600)
    atomic_write_bytes(written[0], b"again")
    assert mode(written[0]) == expected and written[0].read_bytes() == b"again"
    assert not [p for p in tmp_path.rglob(".*") if p.is_file()]  # no temporary left


def test_a_failed_write_leaves_neither_file_nor_temporary(tmp_path):
    with pytest.raises(TypeError):
        atomic_write_json(tmp_path / "bad.json", {"x": object()})
    with pytest.raises(TypeError):
        atomic_write_bytes(tmp_path / "bad.bin", "not bytes")  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []
