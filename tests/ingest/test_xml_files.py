"""ExternalLoads and InverseDynamicsTool setup files: both OpenSim dialects, and their errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import UnloaderError
from pipeline.opensim.external_loads import read_external_loads, read_grf
from pipeline.opensim.setup_files import read_id_setup
from pipeline.opensim.storage import read_storage
from pipeline.paths import shipped_file

DATA = Path(__file__).resolve().parent / "data"


def test_opensim3_external_loads_of_subject01():
    loads = read_external_loads(shipped_file("datasets", "subject01/subject01_walk1_grf.xml"))
    assert [(l.name, l.body) for l in loads] == [("right", "calcn_r"), ("left", "calcn_l")]
    right = loads[0]
    assert right.force_expressed_in == "ground" and right.point_expressed_in == "ground"
    assert right.force.shape == right.point.shape == right.torque.shape == (1501, 3)
    # first GRF row: 0 101.5119767 745.4661142 -47.44870554 0.37898285 -0.0075 0.12774652 ...
    np.testing.assert_array_equal(right.force[0], [101.5119767, 745.4661142, -47.44870554])
    np.testing.assert_array_equal(right.point[0], [0.37898285, -0.0075, 0.12774652])
    np.testing.assert_array_equal(right.torque[0], [0.0, 13.53783445, 0.0])


def test_opensim4_external_loads_of_lenhart2015():
    loads = read_external_loads(shipped_file("datasets", "lenhart2015/overground_17_ext_loads.xml"))
    assert [(l.name, l.body) for l in loads] == [("FP1", "calcn_l"), ("FP2", "calcn_r"), ("FP3", "calcn_l")]
    assert loads[1].force[:, 1].max() == pytest.approx(846.8456, abs=1e-3)


def test_given_grf_table_is_used_instead_of_the_datafile():
    grf = read_storage(DATA / "mini_grf.mot", rotational=())
    loads = read_external_loads(shipped_file("datasets", "subject01/subject01_walk1_grf.xml"), grf)
    assert loads[0].force.shape == (121, 3)


def test_disabled_forces_are_skipped_in_both_dialects():
    assert [l.name for l in read_external_loads(DATA / "disabled_left.xml")] == ["right"]  # appliesForce false
    assert [l.name for l in read_external_loads(DATA / "opensim3_disabled.xml")] == ["right"]  # isDisabled true


def test_missing_column_names_the_xml_line_and_the_grf_file():
    with pytest.raises(UnloaderError) as info:
        read_external_loads(DATA / "missing_column.xml")
    error = info.value
    assert Path(error.file).name == "missing_column.xml" and error.line == 9
    assert "mini_grf.mot" in str(error) and "ground_force_qx" in str(error) and "'right'" in str(error)


def test_missing_datafile():
    with pytest.raises(UnloaderError) as info:
        read_external_loads(DATA / "missing_datafile.xml")
    assert info.value.line == 24 and "no_such_grf.mot" in str(info.value)


def test_malformed_xml_reports_line_and_column():
    with pytest.raises(UnloaderError) as info:
        read_external_loads(DATA / "malformed.xml")
    assert info.value.line == 6 and isinstance(info.value.column, int)
    assert "mismatched tag" in str(info.value)


def test_a_storage_file_is_not_an_external_loads_file():
    with pytest.raises(UnloaderError, match=r"an OpenSim storage file \(.mot/.sto data\), not XML: give the ExternalLoads .xml"):
        read_external_loads(DATA / "valid_v1.mot")
    with pytest.raises(UnloaderError, match="not an OpenSim ExternalLoads file"):
        read_external_loads(DATA / "setup_input_directory.xml")


def test_read_grf_reads_the_datafile_without_angle_conversion():
    grf = read_grf(DATA / "mini_grf.xml")
    assert grf.in_degrees is True and not any(grf.rotational)
    assert grf.column("ground_force_px")[0] == 0.3


# --------------------------------------------------------------------------- ID setup


def test_subject01_id_setup():
    setup = read_id_setup(shipped_file("datasets", "subject01/subject01_Setup_InverseDynamics.xml"))
    folder = shipped_file("datasets", "subject01/subject01_walk1_ik.mot").resolve().parent
    assert setup.name == "subject01_walk1"
    assert setup.model_file == folder / "subject01_simbody.osim"
    assert setup.coordinates_file == folder / "subject01_walk1_ik.mot"
    assert setup.external_loads_file == folder / "subject01_walk1_grf.xml"
    assert setup.time_range == (0.4, 1.6)
    assert setup.lowpass_cutoff_hz == 6.0
    assert setup.forces_to_exclude == ["Muscles"]
    assert setup.results_directory == folder / "ResultsInverseDynamics"
    assert setup.output_gen_force_file == folder / "ResultsInverseDynamics" / "inverse_dynamics.sto"
    assert setup.missing_inputs() == []


def test_lenhart_id_setup_points_outside_the_dataset_gracefully():
    setup = read_id_setup(shipped_file("datasets", "lenhart2015/inverse_dynamics_settings.xml"))
    assert setup.time_range == (1.26, 2.32)
    assert setup.coordinates_file.name == "walking_values.sto"
    assert set(setup.missing_inputs()) == {"model_file", "coordinates_file", "external_loads_file"}
    beside = setup.with_inputs_beside_setup()
    assert beside.missing_inputs() == []
    assert beside.coordinates_file == shipped_file("datasets", "lenhart2015/walking_values.sto").resolve()


def test_input_directory_and_no_filter():
    setup = read_id_setup(DATA / "setup_input_directory.xml")
    assert setup.coordinates_file == DATA / "inputs" / "ik.mot"
    assert setup.external_loads_file == DATA / "inputs" / "grf.xml"
    assert setup.model_file == DATA / "model.osim"  # the model is not an input-directory file
    assert setup.lowpass_cutoff_hz is None  # -1: no filtering
    assert setup.forces_to_exclude == ["Muscles", "Actuators"]
    assert setup.output_gen_force_file == DATA / "results" / "id.sto"


def test_bad_time_range():
    with pytest.raises(UnloaderError) as info:
        read_id_setup(DATA / "setup_bad_time_range.xml")
    assert info.value.line == 7 and "two numbers" in str(info.value)
