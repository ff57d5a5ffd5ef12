"""Atomic writes (hetswarm.io): folders made on demand, failures as one UserError, the old file kept."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from hetswarm import io
from hetswarm.errors import UserError
from hetswarm.interrupt import Interrupted


def test_a_write_creates_its_folder_and_parents(tmp_path):
    target = tmp_path / "a" / "b" / "c.json"
    io.write_json(target, {"x": 1})
    assert io.read_json(target) == {"x": 1}


def test_a_file_in_the_way_of_a_folder_is_one_error(tmp_path):
    (tmp_path / "runs").write_text("not a folder")
    with pytest.raises(UserError, match="'runs'? is a file|is a file"):
        io.write_text(tmp_path / "runs" / "x" / "out.txt", "hello")
    with pytest.raises(UserError, match="is a file"):
        io.writable_dir(tmp_path / "runs")


def test_an_impossible_place_is_refused_before_any_work():
    with pytest.raises(UserError):
        io.writable_dir("/proc/hetswarm-test/out")
    with pytest.raises(UserError):
        io.write_text("/proc/hetswarm-test/out.txt", "x")


@pytest.mark.parametrize("failure", [OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), Interrupted(2)])
def test_a_failed_write_keeps_the_old_file_and_leaves_no_temp_file(tmp_path, monkeypatch, failure):
    """Disk full or Ctrl-C in the middle of a write: the previous version stays, whole."""
    target = tmp_path / "best.json"
    io.write_json(target, {"old": True})

    def broken(fd):
        raise failure

    monkeypatch.setattr(os, "fsync", broken)
    with (
        pytest.raises(type(failure))
        if isinstance(failure, Interrupted)
        else pytest.raises(UserError, match="No space left")
    ):
        io.write_json(target, {"new": True})
    assert io.read_json(target) == {"old": True}
    assert [p.name for p in tmp_path.iterdir()] == ["best.json"]


def _central(data: bytes, offset: int, value: int) -> bytes:
    """`data` with the 2-byte field at `offset` of its first central directory header set to `value`."""
    at = data.index(b"PK\x01\x02") + offset
    return data[:at] + value.to_bytes(2, "little") + data[at + 2 :]


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda b: _central(b, 6, 109), id="version-10.9"),  # zipfile: NotImplementedError
        pytest.param(lambda b: _central(b, 10, 99), id="method-aes"),
        pytest.param(lambda b: _central(b, 8, 1), id="encrypted"),  # zipfile: RuntimeError
        pytest.param(lambda b: b[: len(b) // 2], id="truncated"),
        pytest.param(lambda b: b"PK\x05\x06" + b"\x00" * 18, id="empty-zip"),
    ],
)
def test_a_damaged_npz_is_one_error(tmp_path, damage):
    """Whatever zipfile raises for a damaged archive (an unknown version or method, a cut) is one line."""
    path = tmp_path / "a.npz"
    io.save_npz(path, compressed=False, w=np.array([1.0, 2.0]))
    damaged = damage(path.read_bytes())
    assert damaged != path.read_bytes()
    path.write_bytes(damaged)
    with pytest.raises(UserError, match="a.npz"):
        io.load_npz(path, required=("w",))
