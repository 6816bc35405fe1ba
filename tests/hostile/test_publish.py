"""A result set is published whole or not at all.

``unloader run`` writes a trial's whole set (results file, config, .sto files) to a staging
directory inside the output directory and moves it into place at the end. A full disk at
any write, or a failure while moving, must leave the previous set byte-for-byte intact, no
staging directory or temporary file behind, and one error line. A full disk is simulated in
this process (a real one needs a tiny tmpfs, i.e. root): the write writes half its bytes,
then fails with ENOSPC, as a full disk does.
"""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest

from hostile_helpers import assert_refused, copy_trial, own_trial_args, run_inprocess, snapshot
from pipeline.files import STAGING_PREFIX

OTHER_CONFIG = "[contact]\noa_fraction = 0.6\n"  # a rerun that would change every output


@pytest.fixture(scope="module")
def previous_set(tmp_path_factory):
    """(trial folder, output folder) holding one complete result set of the copied trial."""
    from pipeline.cli import main

    root = tmp_path_factory.mktemp("previous")
    trial, out = copy_trial(root / "trial"), root / "out"
    assert main([str(a) for a in own_trial_args(trial, out)]) == 0
    return trial, out


def _fresh_copy(previous_set, tmp_path) -> tuple[Path, Path, Path]:
    trial, out = previous_set
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    config = tmp_path / "other.toml"
    config.write_text(OTHER_CONFIG)
    return trial, copy, config


def _leftovers(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.startswith(STAGING_PREFIX) or p.name.endswith(".partial")]


@pytest.mark.parametrize("fail_at", [1, 2, 4], ids=["results file", "config", "an .sto file"])
def test_disk_full_leaves_the_previous_set_intact(fail_at, previous_set, tmp_path, capsys, monkeypatch):
    trial, out, config = _fresh_copy(previous_set, tmp_path)
    before = snapshot(out)
    import pipeline.files

    real_write, calls = pipeline.files.write_pieces, []

    def full_disk(handle, pieces):  # every atomic write's bytes go through write_pieces
        calls.append(handle)
        if len(calls) == fail_at:
            data = b"".join(bytes(memoryview(p).cast("B")) for p in pieces)
            real_write(handle, [data[: len(data) // 2]])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(handle, pieces)

    monkeypatch.setattr(pipeline.files, "write_pieces", full_disk)
    outcome = run_inprocess(capsys, *own_trial_args(trial, out, "-c", config))
    assert len(calls) >= fail_at, "the simulated disk was never full"
    assert_refused(outcome, "No space left on device", "earlier results are intact")
    assert snapshot(out) == before
    assert _leftovers(out) == []


def test_failure_while_moving_into_place_rolls_back(previous_set, tmp_path, capsys, monkeypatch):
    """The moves are renames; if one fails half-way, what was moved goes back."""
    import pipeline.files

    trial, out, config = _fresh_copy(previous_set, tmp_path)
    before = snapshot(out)
    real_rename, calls = os.rename, []

    def failing_rename(source, target):
        calls.append(source)
        if len(calls) == 8:  # after the old set moved aside and part of the new one moved in
            raise OSError(errno.EIO, os.strerror(errno.EIO), str(target))
        return real_rename(source, target)

    monkeypatch.setattr(pipeline.files.os, "rename", failing_rename)
    outcome = run_inprocess(capsys, *own_trial_args(trial, out, "-c", config))
    assert len(calls) >= 8
    assert_refused(outcome, os.strerror(errno.EIO))
    assert snapshot(out) == before
    assert _leftovers(out) == []


def test_rerun_replaces_the_set_whole_and_cleans_stale_staging(previous_set, tmp_path, capsys):
    trial, out, config = _fresh_copy(previous_set, tmp_path)
    results = next(out.glob("*/*.h5"))
    stale = out / f"{STAGING_PREFIX}killed"
    (stale / results.parent.name).mkdir(parents=True)
    (stale / results.parent.name / results.name).write_bytes(b"half")
    partial = results.with_name(f".{results.name}.x1.partial")
    partial.write_bytes(b"half")
    leftover_plot = results.with_name(f"{results.stem}_plots")
    leftover_plot.mkdir()
    (leftover_plot / "old.png").write_bytes(b"old")
    before = snapshot(out)

    outcome = run_inprocess(capsys, *own_trial_args(trial, out, "-c", config))
    assert outcome.status == 0, outcome.stderr
    after = snapshot(out)
    assert _leftovers(out) == [] and not stale.exists()
    assert not leftover_plot.exists(), "an output of the old set stayed mixed into the new one"
    changed = {Path(name).name for name in after if after[name] != before.get(name)}
    stem = results.stem  # every output the OA fraction changes is new (the inverse dynamics do not depend on it)
    assert changed == {f"{stem}.h5", f"{stem}.config.toml", f"{stem}_knee_loads.sto", f"{stem}_brace_control.sto",
                       f"{stem}_unloading_per_torque.sto"}, changed
    assert results.with_name(f"{stem}_inverse_dynamics.sto").is_file()
    assert "oa_fraction = 0.6" in results.with_suffix(".config.toml").read_text()


def test_atomic_write_of_pieces_leaves_nothing_half_written(tmp_path, monkeypatch):
    """atomic_write_bytes writes its pieces (a header and numpy text blocks) through the descriptor of
    a new file beside the target, mode 0666 less the umask; a failure part-way leaves the earlier
    file as it was and no temporary file; a folder the target needs is made."""
    import stat as stat_

    import numpy as np

    import pipeline.files
    from pipeline.files import atomic_write_bytes

    target = tmp_path / "new" / "out.sto"
    atomic_write_bytes(target, [b"head\n", np.frombuffer(b"1.5\t2\n", dtype=np.uint8), memoryview(b"end\n")])
    assert target.read_bytes() == b"head\n1.5\t2\nend\n"
    umask = os.umask(0)
    os.umask(umask)
    assert stat_.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    real_write, calls = pipeline.files.write_pieces, []

    def failing(handle, pieces):
        calls.append(handle)
        real_write(handle, [b"half"])
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(pipeline.files, "write_pieces", failing)
    with pytest.raises(OSError):
        atomic_write_bytes(target, b"the new text")
    assert calls and target.read_bytes() == b"head\n1.5\t2\nend\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.sto"]
