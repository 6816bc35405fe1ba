"""Replacing an earlier output file (pipeline/files.py: publish).

The new file is renamed over the old one (atomic); the old file's blocks are freed afterwards, by
a worker thread, through a second name made for it in the temporary directory: the rename does
not wait for the file system to free them. The path always names a whole file (the old or the
new), a failed rename leaves the old file and no second name, and a finished process leaves no
second name behind.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from pipeline import files


def _asides(pid: int | None = None) -> list[str]:
    prefix = f".unloader-replaced-{pid if pid is not None else os.getpid()}-"
    return [name for name in os.listdir(tempfile.gettempdir()) if name.startswith(prefix)]


def _removals_done() -> None:
    executor = files._REMOVER["executor"]
    if executor is not None and files._REMOVER["pid"] == os.getpid():
        executor.submit(lambda: None).result()  # one worker, in order: every earlier removal is done


def test_the_old_file_is_freed_after_the_rename(tmp_path):
    path = tmp_path / "id.sto"
    files.atomic_write_bytes(path, b"old" * 100_000)
    with open(path, "rb") as old:
        files.atomic_write_bytes(path, b"new")
        assert path.read_bytes() == b"new"
        assert old.read() == b"old" * 100_000  # the old file whole until its last name goes
        _removals_done()
        assert os.fstat(old.fileno()).st_nlink == 0  # no name left: freed once closed
    assert _asides() == [] and sorted(p.name for p in tmp_path.iterdir()) == ["id.sto"]


def test_a_failed_rename_keeps_the_old_file_and_no_second_name(tmp_path, monkeypatch):
    path = tmp_path / "id.sto"
    files.atomic_write_bytes(path, b"old")

    def refuse(*args):
        raise OSError(errno.EIO, "input/output error")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError):
        files.atomic_write_bytes(path, b"new")
    _removals_done()
    assert path.read_bytes() == b"old" and os.stat(path).st_nlink == 1 and _asides() == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["id.sto"]  # the temporary file removed too


def test_without_a_second_name_the_file_is_replaced_as_before(tmp_path, monkeypatch):
    path = tmp_path / "id.sto"
    files.atomic_write_bytes(path, b"old")

    def cross_device(*args, **kwargs):
        raise OSError(errno.EXDEV, "invalid cross-device link")

    monkeypatch.setattr(os, "link", cross_device)
    files.atomic_write_bytes(path, b"new")
    assert path.read_bytes() == b"new" and _asides() == []


def test_a_link_at_the_path_is_replaced_and_its_target_kept(tmp_path):
    target = tmp_path / "target.sto"
    target.write_bytes(b"target")
    link = tmp_path / "id.sto"
    link.symlink_to(target)
    files.atomic_write_bytes(link, b"new")
    _removals_done()
    assert not link.is_symlink() and link.read_bytes() == b"new"
    assert target.read_bytes() == b"target" and os.stat(target).st_nlink == 1 and _asides() == []


def test_a_process_that_ends_right_after_replacing_leaves_no_second_name(tmp_path):
    script = (
        "import os, sys\n"
        "from pipeline.files import atomic_write_bytes\n"
        f"path = {str(tmp_path / 'id.sto')!r}\n"
        "for k in range(5):\n"
        "    atomic_write_bytes(path, bytes(2_000_000) + bytes([k]))\n"
        "print(os.getpid())\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(files.__file__).resolve().parents[1])}
    pid = int(subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                             check=True).stdout)
    assert _asides(pid) == []
    assert (tmp_path / "id.sto").read_bytes()[-1] == 4
