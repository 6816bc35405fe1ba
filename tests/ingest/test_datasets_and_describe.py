"""Every shipped storage file reads with the counts its header declares; describe() output;
the docstring examples of the ingest modules."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

from pipeline.errors import UnloaderError
from pipeline.ingest import describe, storage_kind
from pipeline.opensim.storage import read_storage
from pipeline.paths import data_dir, shipped_file

SHIPPED_STORAGE = sorted(p for p in data_dir("datasets").rglob("*") if p.suffix in (".mot", ".sto"))


def test_the_shipped_datasets_hold_storage_files():
    names = {p.name for p in SHIPPED_STORAGE}
    assert {"subject01_walk1_ik.mot", "subject01_walk1_grf.mot", "overground_17_grf.mot", "walking_values.sto"} <= names


@pytest.mark.parametrize("path", SHIPPED_STORAGE, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_storage_reads_with_its_declared_counts(path):
    table = read_storage(path, min_rows=4)
    header = {k.lower(): v for k, v in table.header.items()}
    assert "nrows" in header and "ncolumns" in header, "shipped files declare their counts"
    assert len(table.time) == int(header["nrows"])
    if int(header.get("version", "0")) <= 1:  # OpenSim's legacy reader relies on nColumns
        assert table.data.shape[1] == int(header["ncolumns"]) - 1
    else:  # version 2+: OpenSim ignores nColumns (Rajagopal's coordinates.sto says 40 for 32)
        assert table.data.shape[1] == len(table.raw_columns)


@pytest.mark.parametrize(
    ("relative", "kind"),
    [
        ("subject01/subject01_walk1_ik.mot", "kinematics"),
        ("lenhart2015/walking_values.sto", "kinematics"),
        ("subject01/subject01_walk1_grf.mot", "ground reaction"),
        ("lenhart2015/overground_17_grf.mot", "ground reaction"),
        ("subject01/subject01_walk1_id_opensim46.sto", "inverse dynamics"),
        ("lenhart2015/walking_inverse_dynamics.sto", "inverse dynamics"),
        ("subject01/subject01_walk1_jr_knee_in_tibia.sto", "joint reaction"),
        ("subject01/subject01_walk1_so_force.sto", "muscle"),
        ("lenhart2015/walking_force.sto", "muscle"),
    ],
)
def test_storage_kind_is_told_by_the_columns(relative, kind):
    assert storage_kind(read_storage(shipped_file("datasets", relative))).startswith(kind)


def test_describe_grf_reports_rate_range_and_events():
    text = describe(shipped_file("datasets", "subject01/subject01_walk1_grf.mot"))
    assert "kind: ground reaction forces (GRF)" in text
    assert "rows: 1501" in text and "time: 0 to 2.5 s" in text and "rate: 600 Hz" in text
    assert "ground_force_vy: heel strikes [0.618, 1.852] s; toe offs [0.165, 1.409] s" in text


def test_describe_kinematics_reports_units():
    text = describe(shipped_file("datasets", "subject01/subject01_walk1_ik.mot"))
    assert "rate: 60 Hz" in text and "20 rotational coordinate(s) in deg" in text and "3 translational" in text


def test_describe_external_loads_and_setup_files():
    loads = describe(shipped_file("datasets", "lenhart2015/overground_17_ext_loads.xml"))
    assert "FP2: on calcn_r" in loads and "side r: heel strikes [1.263] s" in loads and "contralateral stride" in loads
    setup = describe(shipped_file("datasets", "lenhart2015/inverse_dynamics_settings.xml"))
    assert "InverseDynamicsTool" in setup and "time_range: 1.26 to 2.32 s" in setup and "(missing;" in setup


def test_describe_passes_on_input_errors():
    with pytest.raises(UnloaderError):
        describe(Path(__file__).parent / "data" / "nan_cell.mot")


@pytest.mark.parametrize(
    "module",
    ["pipeline.opensim.storage", "pipeline.opensim.external_loads", "pipeline.opensim.setup_files", "pipeline.ingest", "pipeline.datasets"],
)
def test_docstring_examples(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
