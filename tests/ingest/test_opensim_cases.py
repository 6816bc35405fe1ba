"""Each header/file case of issue #11 item 4, read as OpenSim 4.6's own Storage reads it.

``opensim.Storage`` is the reader of OpenSim's InverseDynamicsTool (``Storage(coordinates_file)``):
where it reads a file, we read the same numbers in the same unit; where it refuses or misreads
one, we refuse it with one line naming the file, the line and the fix. Requires the ``opensim``
package (tests/_opensim.py: skipped without it, required in CI).
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np
import pytest

from _opensim import require_opensim
from pipeline.describe import describe
from pipeline.errors import UnloaderError
from pipeline.ingest import GaitEventConfig, load_trial
from pipeline.opensim.external_loads import read_external_loads
from pipeline.opensim.storage import read_storage, units_note
from pipeline.paths import data_dir

osim = require_opensim()

DATA = Path(__file__).resolve().parent / "data"
DATASETS = data_dir("datasets")
THIRD_PARTY = sorted(
    p for folder in ("rajagopal_walk", "walk_armless", "gait2392", "subject01", "lenhart2015")
    for p in (DATASETS / folder).iterdir() if p.suffix in (".mot", ".sto")
)
FILE_NUMBERS = ()  # read_storage(rotational=()): the numbers as written, no unit conversion


def opensim_storage(path: Path):
    """(time, data, labels, in_degrees) as opensim.Storage reads ``path``."""
    storage = osim.Storage(str(path))
    rows = [storage.getStateVector(i) for i in range(storage.getSize())]
    time = np.array([r.getTime() for r in rows])
    data = np.array([[r.getData().get(j) for j in range(r.getSize())] for r in rows])
    labels = [storage.getColumnLabels().get(j) for j in range(storage.getColumnLabels().size())]
    return time, data, labels, storage.isInDegrees()


def assert_reads_like_opensim(path: Path):
    ours = read_storage(path, rotational=FILE_NUMBERS)
    time, data, labels, in_degrees = opensim_storage(path)
    assert ours.in_degrees == in_degrees, units_note(ours)
    assert labels[1:] == ours.raw_columns
    np.testing.assert_array_equal(ours.time, time)
    np.testing.assert_array_equal(ours.data, data.reshape(ours.data.shape))
    return ours


# --------------------------------------------------------------------------- shipped and third-party files


@pytest.mark.parametrize("path", THIRD_PARTY, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_shipped_and_third_party_files_read_like_opensim_storage(path):
    assert_reads_like_opensim(path)


def test_the_third_party_files_cover_the_families():
    assert {p.parent.name for p in THIRD_PARTY} == {"rajagopal_walk", "walk_armless", "gait2392", "subject01", "lenhart2015"}


# --------------------------------------------------------------------------- inDegrees


@pytest.mark.parametrize(
    ("name", "degrees", "note"),
    [
        ("no_indegrees_no_version.mot", True, "no inDegrees line: taken as degrees, as OpenSim does"),
        ("no_indegrees_no_version.sto", False, "no inDegrees line: taken as radians, as OpenSim does"),
        ("no_indegrees_v1.mot", False, "no inDegrees line: taken as radians, as OpenSim does"),
        ("indegrees_no_without_version.mot", True, "OpenSim reads a .mot without a version line in degrees"),
        ("valid_v1.mot", True, "file declares inDegrees=yes"),
    ],
)
def test_in_degrees_is_decided_as_opensim_decides(name, degrees, note):
    ours = assert_reads_like_opensim(DATA / name)
    assert ours.in_degrees is degrees and note in units_note(ours)
    converted = read_storage(DATA / name)
    scale = np.pi / 180 if degrees else 1.0
    np.testing.assert_allclose(converted.column("knee_angle_r"), ours.column("knee_angle_r") * scale, rtol=1e-15)


def test_inspect_says_how_a_missing_in_degrees_was_taken():
    text = describe(DATA / "no_indegrees_no_version.mot")
    assert "no inDegrees line: taken as degrees, as OpenSim does" in text
    assert "declares inDegrees" not in text


# --------------------------------------------------------------------------- nRows / nColumns


@pytest.mark.parametrize("name", ["ncolumns_mismatch_v3.sto", "nrows_mismatch.mot"])
def test_count_inconsistencies_opensim_tolerates_are_tolerated(name):
    ours = assert_reads_like_opensim(DATA / name)
    assert ours.data.shape == (5, 2)


def test_rajagopal_coordinates_with_a_wrong_ncolumns_read_like_opensim():
    path = DATASETS / "rajagopal_walk" / "coordinates.sto"
    ours = assert_reads_like_opensim(path)
    assert ours.header["nColumns"] == "40" and ours.data.shape[1] == 31


@pytest.mark.parametrize(
    ("name", "line", "words"),
    [
        ("ncolumns_mismatch.sto", 4, "misread"),
        ("nrows_below_rows.mot", 3, "only the first 4"),
        ("legacy_no_nrows.mot", 3, "would read no row"),
    ],
)
def test_legacy_counts_opensim_misreads_are_refused(name, line, words):
    with pytest.raises(UnloaderError) as info:
        read_storage(DATA / name)
    assert info.value.line == line and words in str(info.value) and "\n" not in str(info.value)
    time, _, _, _ = opensim_storage(DATA / name)
    written = read_storage(DATA / "valid_v1.mot").time  # the same five rows, correctly counted
    assert len(time) != len(written) or not np.array_equal(time, written)  # OpenSim gets them wrong


@pytest.mark.parametrize(("name", "line"), [("legacy_no_counts.sto", 3), ("legacy_no_ncolumns.mot", 3)])
def test_legacy_headers_opensim_refuses_are_refused(name, line):
    with pytest.raises(UnloaderError) as info:
        read_storage(DATA / name)
    assert info.value.line == line and "OpenSim 4.6" in str(info.value)
    with pytest.raises(Exception):
        osim.Storage(str(DATA / name))


# --------------------------------------------------------------------------- SIMM / OpenSim 1-2 headers

GAIT2392 = DATASETS / "gait2392"
SIMM_SOURCES = ["subject01_walk1_grf.mot", "subject01_walk1_ik.mot", "subject01_walk1_jr_knee_l_in_tibia.sto"]


def simm_header(form: str, name: str, n_rows: int, n_columns: int, t0: float, t1: float) -> list[str]:
    """The header lines of one legacy form: SIMM's (``name``/``datacolumns``/``datarows``/``range``), the
    same after a bare name line and ``version=1`` (OpenSim 1-2), or the short ``nr``/``nc`` keys."""
    counts = [f"datacolumns {n_columns}", f"datarows {n_rows}", f"range {t0:g} {t1:g}"]
    return {
        "simm": [f"name {name}", *counts],
        "simm_v1": [name, "version=1", *counts],
        "nr_nc": [name, f"nr={n_rows}", f"nc={n_columns}"],
    }[form]


def with_header(source: Path, folder: Path, header: list[str]) -> Path:
    """``source`` (its column line and rows unchanged) under another header, written in ``folder``."""
    lines = source.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    folder.mkdir(exist_ok=True)
    path = folder / source.name
    path.write_text("\n".join([*header, "endheader", *lines[end + 1:]]) + "\n")
    return path


def as_form(source: Path, folder: Path, form: str) -> Path:
    original = read_storage(source, rotational=FILE_NUMBERS)
    header = simm_header(form, source.name, len(original.time), len(original.columns) + 1,
                         float(original.time[0]), float(original.time[-1]))
    return with_header(source, folder, header)


@pytest.mark.parametrize("form", ["simm", "simm_v1", "nr_nc"])
@pytest.mark.parametrize("name", SIMM_SOURCES)
def test_simm_and_opensim_2_headers_read_like_opensim(tmp_path, form, name):
    """``datarows``/``datacolumns`` (time included; ``range`` ignored) or ``nr``/``nc``: the rows and columns
    opensim.Storage reads, the numbers of the nRows/nColumns original; the unit rule applies as ever (no
    version line: a .mot in degrees)."""
    path = as_form(GAIT2392 / name, tmp_path, form)
    ours = assert_reads_like_opensim(path)
    original = read_storage(GAIT2392 / name, rotational=FILE_NUMBERS)
    assert ours.raw_columns == original.raw_columns
    np.testing.assert_array_equal(ours.time, original.time)
    np.testing.assert_array_equal(ours.data, original.data)
    assert ours.header["nRows"] == str(len(original.time)) and ours.header["name"] == name
    assert ours.in_degrees is (form != "simm_v1" and name.endswith(".mot"))  # version 0 .mot: degrees


def test_simm_headers_give_the_inverse_dynamics_of_the_originals(tmp_path):
    """`unloader id` on the IK and GRF with SIMM headers writes the file it writes for the originals."""
    from pipeline.cli import main

    simm = tmp_path / "simm"
    as_form(GAIT2392 / "subject01_walk1_ik.mot", simm, "simm")
    as_form(GAIT2392 / "subject01_walk1_grf.mot", simm, "simm_v1")
    shutil.copy(GAIT2392 / "subject01_walk1_grf.xml", simm)
    model = str(GAIT2392 / "subject01_gait2392.osim")
    outputs = []
    for folder in (GAIT2392, simm):
        outputs.append(tmp_path / f"{folder.name}_id.sto")
        args = [str(folder / "subject01_walk1_ik.mot"), str(folder / "subject01_walk1_grf.xml"), "-o", str(outputs[-1])]
        assert main(["-q", "id", model, *args]) == 0
    assert outputs[0].read_bytes() == outputs[1].read_bytes()


def test_inspect_reads_a_simm_header(tmp_path):
    text = describe(as_form(GAIT2392 / "subject01_walk1_grf.mot", tmp_path, "simm"))
    assert "rows: 1501   columns: 18 (+ time)" in text and "ground reaction forces" in text


@pytest.mark.parametrize(
    ("header", "line", "words"),
    [
        (["walk", "version=1", "nrows=5", "ncolumns=3"], 5, "'nrows' on line 3 and 'ncolumns' on line 4 not read"),
        (["walk", "DataColumns 3", "DataRows 5"], 4, "'DataColumns' on line 2 and 'DataRows' on line 3 not read"),
        (["name walk", "range 0 0.04"], 3, "no row or column count"),
    ],
)
def test_headers_without_a_count_opensim_reads_are_refused(tmp_path, header, line, words):
    """Storage::parseHeaders takes nRows/datarows/nr and nColumns/datacolumns/nc with their case only."""
    path = with_header(DATA / "valid_v1.mot", tmp_path, header)
    with pytest.raises(UnloaderError) as info:
        read_storage(path)
    assert info.value.line == line and words in str(info.value) and "OpenSim 4.6 refuses it" in str(info.value)
    with pytest.raises(Exception):
        osim.Storage(str(path))


def test_a_datacolumns_without_time_opensim_misreads_is_refused_naming_its_key(tmp_path):
    path = with_header(DATA / "valid_v1.mot", tmp_path, ["name walk", "datacolumns 2", "datarows 5"])
    with pytest.raises(UnloaderError) as info:
        read_storage(path)
    assert info.value.line == 2 and "declares datacolumns=2" in str(info.value) and "write datacolumns=3" in str(info.value)
    time, _, _, _ = opensim_storage(path)
    assert not np.array_equal(time, read_storage(DATA / "valid_v1.mot").time)  # OpenSim reads numbers as times


def test_a_count_given_twice_is_taken_once_when_the_same_and_refused_when_not(tmp_path):
    same = with_header(DATA / "valid_v1.mot", tmp_path / "same", ["walk", "nRows=5", "datarows 5", "nColumns=3"])
    assert assert_reads_like_opensim(same).data.shape == (5, 2)
    two = with_header(DATA / "valid_v1.mot", tmp_path / "two", ["walk", "nRows=4", "datarows 5", "nColumns=3"])
    with pytest.raises(UnloaderError) as info:
        read_storage(two)
    assert info.value.line == 3 and "nRows=4 on line 2, datarows=5 here" in str(info.value)


# --------------------------------------------------------------------------- columns, paths, windows


def test_columns_the_model_lacks_are_ignored_with_one_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="pipeline.ingest"):
        trial = load_trial(DATA / "extra_columns.mot", DATA / "mini_grf.xml", mass=70.0, height=1.75,
                           model_coordinates={"pelvis_tx": False, "knee_angle_r": True})
    assert trial.coordinate_names == ["pelvis_tx", "knee_angle_r"]
    messages = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(messages) == 1 and "RASI_x" in messages[0] and "arm_flex_r" in messages[0]


def test_arm_columns_of_the_armless_subject_are_ignored(caplog):
    armless = DATASETS / "walk_armless"
    model = osim.Model(str(armless / "subject_walk_armless_18musc.osim"))
    coordinates = {c.getName(): c.getMotionType() == 1 for c in model.getCoordinateSet()}  # 1: Rotational
    with caplog.at_level(logging.WARNING, logger="pipeline.ingest"):
        trial = load_trial(armless / "subject_walk_armless_coordinates.mot", armless / "subject_walk_armless_external_loads.xml",
                           mass=75.0, height=1.8, model_coordinates=coordinates)
    ignored = [r.getMessage() for r in caplog.records if "not coordinates of the model" in r.getMessage()]
    assert len(ignored) == 1 and "arm_flex_r" in ignored[0]
    assert set(trial.coordinate_names) <= set(coordinates)


def test_datafile_with_windows_backslashes_is_resolved_from_the_xml_folder():
    ours = read_external_loads(DATA / "backslash_grf.xml")
    plain = read_external_loads(DATA / "mini_grf.xml")
    assert [l.name for l in ours] == [l.name for l in plain]
    np.testing.assert_array_equal(ours[0].force, plain[0].force)


def test_ik_longer_than_the_grf_needs_only_the_analysed_window_covered():
    d = DATASETS / "gait2392"  # IK 0.5-4.0 s, GRF 0-2.5 s, the setup's time_range 0.5-1.6 s
    with pytest.raises(UnloaderError) as info:  # an explicit window the GRF does not cover
        load_trial(d / "subject01_walk1_ik.mot", d / "subject01_walk1_grf.xml", mass=72.6, height=1.8, window=(0.5, 3.0))
    assert info.value.file.endswith("subject01_walk1_grf.mot") and "--start/--end" in str(info.value)
    trial = load_trial(d / "subject01_walk1_ik.mot", d / "subject01_walk1_grf.xml", mass=72.6, height=1.8, window=(0.5, 1.6))
    assert trial.time[-1] == 4.0 and trial.events.cycle_source == "stride"
    unwindowed = load_trial(d / "subject01_walk1_ik.mot", d / "subject01_walk1_grf.xml", mass=72.6, height=1.8)
    assert unwindowed.window == (0.5, 2.5)  # no window given: the part the GRF covers


def _write_pair(tmp_path: Path, kinematics_start: float) -> tuple[Path, Path]:
    t = kinematics_start + np.arange(11) * 0.01
    rows = "\n".join(f"{float(x)!r}\t{10.0 + i}" for i, x in enumerate(t))
    (tmp_path / "ik.mot").write_text(f"ik\nversion=1\nnRows=11\nnColumns=2\ninDegrees=yes\nendheader\ntime\tknee_angle_r\n{rows}\n")
    g = np.arange(201) * 0.001  # 1 kHz, from 0 s
    force = np.where((g > 0.02) & (g < 0.18), 700.0, 0.0)
    grf_rows = "\n".join(f"{float(x)!r}\t0\t{float(f)!r}\t0\t0\t0\t0\t0\t0\t0" for x, f in zip(g, force))
    cols = "time\tground_force_vx\tground_force_vy\tground_force_vz\tground_force_px\tground_force_py\tground_force_pz\tground_torque_x\tground_torque_y\tground_torque_z"
    (tmp_path / "grf.mot").write_text(f"grf\nversion=1\nnRows=201\nnColumns=10\ninDegrees=no\nendheader\n{cols}\n{grf_rows}\n")
    xml = (DATA / "mini_grf.xml").read_text().replace("mini_grf.mot", "grf.mot")
    xml = xml[: xml.index('<ExternalForce name="left">')] + xml[xml.index("</objects>"):]
    (tmp_path / "grf.xml").write_text(xml)
    return tmp_path / "ik.mot", tmp_path / "grf.xml"


def test_a_window_starting_a_fraction_of_a_sample_early_passes_the_grf_check(tmp_path):
    ik, xml = _write_pair(tmp_path, -2e-6)  # OpenSim's padded 6 Hz window on a GRF from 0 s
    trial = load_trial(ik, xml, mass=70.0, height=1.75, gait=GaitEventConfig(stride_time_s=1.0))
    assert trial.time[0] == -2e-6


def test_a_window_starting_a_sample_early_is_refused(tmp_path):
    ik, xml = _write_pair(tmp_path, -0.001)  # a whole GRF sample before the record
    with pytest.raises(UnloaderError) as info:
        load_trial(ik, xml, mass=70.0, height=1.75, window=(-0.001, None))
    assert info.value.file.endswith("grf.mot") and "covers 0-0.2 s" in str(info.value)
    trial = load_trial(ik, xml, mass=70.0, height=1.75, gait=GaitEventConfig(stride_time_s=1.0))
    assert trial.window[0] == pytest.approx(0.01)  # no window given: a kinematics sample inside the GRF


def test_the_padded_analysis_window_does_not_trip_the_grf_coverage_in_the_dynamics(tmp_path):
    """OpenSim's padded 6 Hz processing puts the first analysed time 7e-7 s before the first IK
    sample; a GRF record starting 2 µs after it (a plate clock's rounding) is covered within a
    tenth of a GRF sample, in ingest and in the dynamics stage alike."""
    from pipeline.dynamics import DynamicsConfig, inverse_dynamics
    from pipeline.model import load_model
    from pipeline.opensim.storage import write_storage

    d = DATASETS / "gait2392"
    grf = read_storage(d / "subject01_walk1_grf.mot", rotational=())
    keep = grf.time >= 0.5
    grf.time, grf.data = grf.time[keep] + 2e-6, grf.data[keep]
    write_storage(tmp_path / "subject01_walk1_grf.mot", grf)
    shutil.copy(d / "subject01_walk1_grf.xml", tmp_path)
    trial = load_trial(d / "subject01_walk1_ik.mot", tmp_path / "subject01_walk1_grf.xml", mass=72.6, height=1.8,
                       window=(0.5, 1.6))
    result = inverse_dynamics(trial, load_model(str(d / "subject01_gait2392.osim"), brace=False, geometry=False),
                              DynamicsConfig(start_time=0.5, end_time=1.6))
    assert result.time[0] < grf.time[0] - 2e-6  # the analysed window starts before the GRF record
    assert np.isfinite(result.generalized_forces).all()


def test_inspect_says_a_wrong_ncolumns_is_ignored_as_opensim_ignores_it():
    text = describe(DATASETS / "rajagopal_walk" / "coordinates.sto")
    assert "nColumns=40 ignored (version 3" in text and "32 columns" in text


def test_a_setup_with_backslash_paths_and_ik_longer_than_the_grf_gives_opensims_id(tmp_path):
    """gait2392's own setup (time_range 0.4-1.6 s; IK 0.5-4.0 s, GRF 0-2.5 s) with its paths
    written the Windows way, relative to the setup's folder: `unloader id --setup` runs, and its
    generalized forces match OpenSim 4.6's run of the same setup (subject01_walk1_id_opensim46.sto)
    within 1e-4 % of each column's peak."""
    from pipeline.cli import main

    d = DATASETS / "gait2392"
    trial, setup_dir = tmp_path / "trial", tmp_path / "setup"
    shutil.copytree(d, trial)
    setup_dir.mkdir()
    text = (d / "subject01_Setup_InverseDynamics.xml").read_text()
    text = text.replace(" subject01_gait2392.osim ", r" ..\trial\subject01_gait2392.osim ")
    text = text.replace(" subject01_walk1_grf.xml ", r" ..\trial\subject01_walk1_grf.xml ")
    text = text.replace(" subject01_walk1_ik.mot ", r" ..\trial\subject01_walk1_ik.mot ")
    (setup_dir / "setup.xml").write_text(text)
    assert main(["-q", "id", "--setup", str(setup_dir / "setup.xml"), "-o", str(tmp_path / "id.sto")]) == 0
    ours = read_storage(tmp_path / "id.sto", rotational=())
    theirs = read_storage(d / "subject01_walk1_id_opensim46.sto", rotational=())
    np.testing.assert_allclose(ours.time, theirs.time, rtol=0, atol=1e-9)
    reference = theirs.data[:, [theirs.columns.index(c) for c in ours.columns]]
    error = np.abs(ours.data - reference).max(axis=0) / np.abs(reference).max(axis=0)
    assert error.max() < 1e-6, ours.columns[int(np.argmax(error))]


EXTERNAL_LOADS = sorted(
    p for folder in ("rajagopal_walk", "walk_armless", "gait2392", "subject01", "lenhart2015")
    for p in (DATASETS / folder).glob("*.xml") if "<ExternalLoads" in p.read_text()
)


@pytest.mark.parametrize("xml", EXTERNAL_LOADS + [DATA / "mini_grf.xml"], ids=lambda p: f"{p.parent.name}/{p.name}")
def test_external_loads_read_like_opensim(xml):
    """The enabled forces, their bodies, frames and columns, and the data file, as opensim.ExternalLoads reads them."""
    from pipeline.opensim.external_loads import external_loads_datafile

    theirs = osim.ExternalLoads(str(xml), True)
    enabled = [theirs.get(i) for i in range(theirs.getSize()) if theirs.get(i).get_appliesForce()]
    ours = read_external_loads(xml)
    assert [l.name for l in ours] == [f.getName() for f in enabled]
    assert [l.body for l in ours] == [f.get_applied_to_body() for f in enabled]
    assert [l.force_expressed_in for l in ours] == [f.get_force_expressed_in_body() for f in enabled]
    assert [l.point_expressed_in for l in ours] == [f.get_point_expressed_in_body() for f in enabled]
    # OpenSim opens the data file from the xml's folder
    assert external_loads_datafile(xml).resolve() == (xml.parent / theirs.getDataFileName().strip()).resolve()
    time, data, labels, _ = opensim_storage(external_loads_datafile(xml))
    for load, force in zip(ours, enabled):
        columns = [labels.index(force.get_force_identifier() + axis) - 1 for axis in "xyz"]
        np.testing.assert_array_equal(load.force, data[:, columns])
        np.testing.assert_array_equal(load.time, time)
