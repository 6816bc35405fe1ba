"""Conformance with OpenSim itself (tests/_opensim.py: skipped without the ``opensim`` package,
required in CI): OpenSim 4.6 reads the shipped files to the same numbers, and reads back what we write."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.opensim.storage import read_storage, write_storage
from pipeline.paths import data_dir, shipped_file

from _opensim import require_opensim

osim = require_opensim()

SHIPPED_STORAGE = sorted(p for p in data_dir("datasets").rglob("*") if p.suffix in (".mot", ".sto"))


@pytest.mark.parametrize("path", SHIPPED_STORAGE, ids=lambda p: p.name)
def test_same_numbers_as_opensim(path):
    ours = read_storage(path, rotational=())  # no conversion: compare with the file's own numbers
    theirs = osim.TimeSeriesTable(str(path))
    np.testing.assert_array_equal(np.array(theirs.getIndependentColumn()), ours.time)
    np.testing.assert_array_equal(theirs.getMatrix().to_numpy(), ours.data)
    assert list(theirs.getColumnLabels()) == ours.raw_columns


def test_opensim_reads_back_what_we_write(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # OpenSim may write opensim.log in the working directory
    ik = read_storage(shipped_file("datasets", "subject01/subject01_walk1_ik.mot"))
    out = write_storage(tmp_path / "ik_rad.sto", ik)
    table = osim.TimeSeriesTable(str(out))
    assert table.getTableMetaDataAsString("inDegrees") == "no"
    assert list(table.getColumnLabels()) == ik.columns
    np.testing.assert_array_equal(np.array(table.getIndependentColumn()), ik.time)
    np.testing.assert_array_equal(table.getMatrix().to_numpy(), ik.data)
    storage = osim.Storage(str(out))
    assert storage.getSize() == 73 and not storage.isInDegrees()


def test_opensim_reads_every_written_digit(tmp_path, monkeypatch):
    """Numbers of every size (the compiled writer's shortest text): OpenSim 4.6's TimeSeriesTable and
    its legacy Storage reader (the InverseDynamicsTool's) read back the very doubles written."""
    from pipeline.opensim.storage import write_columns

    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(2)
    data = rng.normal(size=(300, 7)) * np.array([1e-9, 1e-3, 1.0, 1e3, 1e6, 1e12, 1e-300])
    data[4, 2], data[5, 3] = 0.0, -0.0
    time = np.arange(300) / 600.0
    out = write_columns(tmp_path / "x.sto", time, [f"c{j}" for j in range(7)], data)
    table = osim.TimeSeriesTable(str(out))
    assert np.array_equal(table.getMatrix().to_numpy(), data)
    storage = osim.Storage(str(out))
    for j in range(7):
        column = osim.ArrayDouble()
        storage.getDataColumn(f"c{j}", column)
        assert np.array_equal([column.get(i) for i in range(column.getSize())], data[:, j])
    times = osim.ArrayDouble()
    storage.getTimeColumn(times)
    assert np.array_equal([times.get(i) for i in range(times.getSize())], time)
