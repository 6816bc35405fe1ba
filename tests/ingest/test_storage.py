"""read_storage / write_storage: every accepted variant and every error, on committed fixtures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import UnloaderError
from pipeline.opensim.storage import (
    is_rotational_name,
    normalise_column_name,
    read_storage,
    rotational_mask,
    write_columns,
    write_storage,
)
from pipeline.paths import shipped_file
from pipeline.trial import Table

DATA = Path(__file__).resolve().parent / "data"
KNEE_DEG = [10.0, 20.0, 30.0, 40.0, 50.0]
PELVIS_TX_M = [0.50, 0.55, 0.60, 0.65, 0.70]


def error_of(name: str, **kwargs) -> UnloaderError:
    with pytest.raises(UnloaderError) as info:
        read_storage(DATA / name, **kwargs)
    return info.value


def assert_where(error: UnloaderError, name: str, line: int, column: int | None = None) -> None:
    """The one-line message starts with FILE:LINE[:COLUMN]."""
    text = str(error)
    assert "\n" not in text
    assert error.file is not None and Path(error.file).name == name
    assert error.line == line, text
    prefix = f"{DATA / name}:{line}:" if column is None else f"{DATA / name}:{line}:{column}:"
    assert text.startswith(prefix), text
    if column is not None:
        assert error.column == column


# --------------------------------------------------------------------------- valid variants


@pytest.mark.parametrize(
    "name",
    [
        "valid_v1.mot",
        "valid_v3_space_keys.sto",
        "valid_comma.sto",
        "valid_spaces.mot",
        "valid_trailing_fields.mot",
    ],
)
def test_header_and_separator_variants_read_the_same_numbers(name):
    table = read_storage(DATA / name)
    assert table.columns == ["pelvis_tx", "knee_angle_r"]
    assert table.in_degrees is True
    np.testing.assert_array_equal(table.time, [0.0, 0.1, 0.2, 0.3, 0.4])
    # translation stays metres, the angle goes to radians
    np.testing.assert_array_equal(table.column("pelvis_tx"), PELVIS_TX_M)
    np.testing.assert_allclose(table.column("knee_angle_r"), np.deg2rad(KNEE_DEG), rtol=0, atol=1e-15)
    assert table.rotational == [False, True]
    assert table.row_lines[0] == table.column_line + 1


def test_space_separated_keys_and_version3_header_are_parsed():
    table = read_storage(DATA / "valid_v3_space_keys.sto")
    assert table.header["nRows"] == "5" and table.header["nColumns"] == "3"
    assert table.header["version"] == "3" and table.header["OpenSimVersion"] == "4.1"
    assert table.header["name"] == "COMAK Model Values"


def test_state_paths_are_normalised_and_speeds_converted():
    table = read_storage(DATA / "valid_state_paths.sto")
    assert table.columns == ["pelvis_tx", "knee_angle_r", "knee_angle_r_speed"]
    assert table.raw_columns[2] == "/jointset/knee_r/knee_angle_r/speed"
    np.testing.assert_allclose(table.column("knee_angle_r_speed"), math.radians(90.0))  # deg/s -> rad/s
    np.testing.assert_array_equal(table.column("pelvis_tx"), PELVIS_TX_M)


def test_header_without_counts_and_radians_is_accepted():
    table = read_storage(DATA / "valid_no_counts.sto")  # version 3: OpenSim ignores the counts
    assert table.in_degrees is False
    np.testing.assert_array_equal(table.column("knee_angle_r"), [0.1, 0.2, 0.3, 0.4])


def test_explicit_rotational_set_overrides_the_naming_rule():
    table = read_storage(DATA / "valid_v1.mot", rotational={"pelvis_tx"})  # deliberately odd
    np.testing.assert_allclose(table.column("pelvis_tx"), np.deg2rad(PELVIS_TX_M))
    np.testing.assert_array_equal(table.column("knee_angle_r"), KNEE_DEG)


def test_grf_with_in_degrees_yes_keeps_forces_unconverted():
    grf = read_storage(shipped_file("datasets", "subject01/subject01_walk1_grf.mot"))
    assert grf.in_degrees is True and not any(grf.rotational)
    assert grf.column("ground_force_vy")[0] == 745.4661142  # N, exactly as written


def test_subject01_ik_translations_stay_metres_and_angles_become_radians():
    ik = read_storage(shipped_file("datasets", "subject01/subject01_walk1_ik.mot"))
    assert ik.column("pelvis_ty")[0] == 1.04545552  # m, untouched
    assert ik.column("knee_angle_r")[0] == pytest.approx(math.radians(-55.24623342), abs=1e-15)


@pytest.mark.parametrize(
    ("name", "rotational"),
    [
        ("knee_angle_r", True),
        ("pf_l_r3", True),
        ("lumbar_extension", True),
        ("knee_angle_r_speed", True),
        ("/jointset/hip_r/hip_flexion_r/value", True),
        ("pelvis_tx", False),
        ("pf_tx_r", False),
        ("knee_ty_r", False),
        ("pf_l_tx", False),
        ("ground_force_vy", False),
        ("1_ground_force_px", False),
        ("ground_torque_x", False),
        ("ground_torque_1_x", False),
        ("knee_r_on_tibia_r_in_tibia_r_fx", False),
        ("knee_angle_r_moment", False),
        ("pelvis_tx_force", False),
        ("calcn_r_right_Fx", False),
        ("/forceset/soleus_r", False),
        ("reserve_knee_angle_r", False),
        ("time", False),
    ],
)
def test_default_rotational_rule(name, rotational):
    assert is_rotational_name(name) is rotational


def test_rotational_mask_with_model_set_includes_speeds():
    assert rotational_mask(["a", "a_speed", "b"], {"a"}) == [True, True, False]


@pytest.mark.parametrize(
    ("raw", "plain"),
    [
        ("/jointset/knee_r/knee_angle_r/value", "knee_angle_r"),
        ("/jointset/knee_r/knee_angle_r/speed", "knee_angle_r_speed"),
        ("/forceset/soleus_r", "soleus_r"),
        ("/forceset/soleus_r/activation", "soleus_r_activation"),
        ("  knee_angle_r ", "knee_angle_r"),
    ],
)
def test_normalise_column_name(raw, plain):
    assert normalise_column_name(raw) == plain


# --------------------------------------------------------------------------- errors


def test_missing_file():
    error = error_of("does_not_exist.mot")
    assert "not found" in str(error) and error.file.endswith("does_not_exist.mot")


def test_missing_endheader():
    error = error_of("missing_endheader.mot")
    assert "endheader" in str(error) and error.line == 12  # end of file: the whole file was scanned


def test_nrows_above_the_rows_is_tolerated_as_opensim_does():
    table = read_storage(DATA / "nrows_mismatch.mot")  # nRows=6, 5 rows: OpenSim reads the 5
    np.testing.assert_array_equal(table.column("pelvis_tx"), PELVIS_TX_M)


def test_nrows_below_the_rows_is_refused():
    error = error_of("nrows_below_rows.mot")
    assert_where(error, "nrows_below_rows.mot", 3)
    assert "nRows=4" in str(error) and "5 data row" in str(error) and "only the first 4" in str(error)


def test_ncolumns_disagreeing_with_column_names():
    error = error_of("ncolumns_mismatch.sto")  # version 1: OpenSim would misread it
    assert_where(error, "ncolumns_mismatch.sto", 4)
    assert "nColumns=4" in str(error) and "misread" in str(error)


def test_non_numeric_cell():
    error = error_of("non_numeric.mot")
    assert_where(error, "non_numeric.mot", 10, 2)
    assert "'abc'" in str(error) and "pelvis_tx" in str(error)


def test_nan_cell():
    error = error_of("nan_cell.mot")
    assert_where(error, "nan_cell.mot", 11, 3)
    assert "not a finite number" in str(error)


def test_inf_cell():
    assert_where(error_of("inf_cell.sto"), "inf_cell.sto", 9, 2)


def test_empty_cell():
    error = error_of("empty_cell.mot")
    assert_where(error, "empty_cell.mot", 9, 2)
    assert "empty cell" in str(error)


def test_time_not_strictly_increasing():
    error = error_of("time_not_increasing.mot")
    assert_where(error, "time_not_increasing.mot", 11, 1)
    assert "strictly increasing" in str(error)


def test_duplicated_columns():
    error = error_of("duplicated_columns.mot")
    assert_where(error, "duplicated_columns.mot", 7, 3)
    assert "duplicated" in str(error) and "column 2" in str(error)


def test_columns_duplicated_after_normalisation():
    error = error_of("duplicated_after_normalise.sto")
    assert_where(error, "duplicated_after_normalise.sto", 7, 3)
    assert "/jointset/knee_r/knee_angle_r/value" in str(error)


def test_too_few_rows():
    error = error_of("too_few_rows.mot", min_rows=4)
    assert error.line == 7 and "3 data row" in str(error) and "at least 4" in str(error)
    assert read_storage(DATA / "too_few_rows.mot").data.shape == (3, 2)  # fine by default


def test_row_with_too_many_cells():
    error = error_of("ragged_row.mot")
    assert_where(error, "ragged_row.mot", 11)
    assert "4 value(s)" in str(error) and "3 column names" in str(error)


def test_row_with_too_few_cells():
    assert_where(error_of("short_row.mot"), "short_row.mot", 12)


def test_first_column_not_time():
    error = error_of("bad_first_column.mot")
    assert_where(error, "bad_first_column.mot", 7, 1)
    assert "'frame'" in str(error)


def test_non_integer_nrows():
    assert_where(error_of("bad_nrows_value.mot"), "bad_nrows_value.mot", 3)


def test_bad_in_degrees_value():
    error = error_of("bad_indegrees.mot")
    assert_where(error, "bad_indegrees.mot", 5)
    assert "'maybe'" in str(error)


def test_header_key_given_twice():
    error = error_of("duplicate_header_key.mot")
    assert_where(error, "duplicate_header_key.mot", 5)
    assert "'nRows' appears twice" in str(error)


def test_vec3_data_type_is_refused():
    assert_where(error_of("datatype_vec3.sto"), "datatype_vec3.sto", 5)


def test_no_column_line_after_endheader():
    assert_where(error_of("no_columns.sto"), "no_columns.sto", 3)  # the endheader line


def test_empty_column_name():
    assert_where(error_of("empty_column_name.mot"), "empty_column_name.mot", 7, 2)


def test_invalid_utf8():
    error = error_of("not_utf8.mot")
    assert error.line == 9 and "UTF-8" in str(error)


def test_directory_instead_of_file():
    with pytest.raises(UnloaderError, match="directory"):
        read_storage(DATA)


# --------------------------------------------------------------------------- writing


def test_round_trip_of_a_shipped_file_is_exact(tmp_path):
    original = read_storage(shipped_file("datasets", "subject01/subject01_walk1_ik.mot"))
    written = write_storage(tmp_path / "ik.sto", original)
    again = read_storage(written)
    assert again.in_degrees is False and again.columns == original.columns
    np.testing.assert_array_equal(again.time, original.time)
    np.testing.assert_array_equal(again.data, original.data)


def test_written_header_is_what_opensim_expects(tmp_path):
    out = write_columns(tmp_path / "f.sto", np.array([0.0, 0.5]), ["knee_angle_r"], np.array([[0.1], [1 / 3]]), name="knee")
    lines = out.read_text().splitlines()
    assert lines[:7] == ["knee", "version=1", "nRows=2", "nColumns=2", "inDegrees=no", "endheader", "time\tknee_angle_r"]
    assert lines[8] == "0.5\t0.3333333333333333"  # repr: full precision


def test_write_is_atomic_and_leaves_no_temporary_file(tmp_path):
    table = Table(np.array([0.0, 1.0]), ["a"], np.array([[1.0], [2.0]]), False)
    write_storage(tmp_path / "a.sto", table)
    with pytest.raises(ValueError):
        write_storage(tmp_path / "a.sto", Table(np.array([0.0, 1.0]), ["a"], np.array([[1.0], [np.nan]]), False))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.sto"]
    np.testing.assert_array_equal(read_storage(tmp_path / "a.sto").data, [[1.0], [2.0]])  # untouched


def _ik_bytes() -> bytes:
    return shipped_file("datasets", "subject01/subject01_walk1_ik.mot").read_bytes()


def test_a_windows_1252_header_comment_is_read_as_opensim_reads_it(tmp_path):
    """A Windows exporter's comment (``–``, ``©``, ``°`` in Windows-1252) in the header: the same
    table as the file without it (OpenSim 4.6's Storage reads it too: red team 4, R4-8)."""
    from pipeline.opensim.storage import read_storage

    raw = _ik_bytes()
    plain, latin = tmp_path / "plain.mot", tmp_path / "latin.mot"
    comment = "exported by Nexus \x96 Gait Lab \xa9 2024, angles in \xb0".encode("latin-1")
    plain.write_bytes(raw.replace(b"endheader", b"exported by Nexus\nendheader", 1))
    latin.write_bytes(raw.replace(b"endheader", comment + b"\nendheader", 1))
    a, b = read_storage(plain), read_storage(latin)
    assert a.columns == b.columns
    np.testing.assert_array_equal(a.data, b.data)
    np.testing.assert_array_equal(a.time, b.time)


def test_a_non_utf8_byte_among_the_numbers_is_still_refused_with_its_place(tmp_path):
    from pipeline.opensim.storage import read_storage

    lines = _ik_bytes().split(b"\n")
    row = next(i for i, line in enumerate(lines) if line.strip().lower() == b"endheader") + 3
    lines[row] = b"\xb0" + lines[row]
    bad = tmp_path / "bad.mot"
    bad.write_bytes(b"\n".join(lines))
    with pytest.raises(UnloaderError, match=r"bad\.mot:%d:1: not a text file \(invalid UTF-8 byte\)" % (row + 1)):
        read_storage(bad)
