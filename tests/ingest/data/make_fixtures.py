"""Writes the small fixture files of ``tests/ingest`` (run once; the outputs are committed).

Each malformed file has exactly one problem, at the line/column the tests expect.
``python tests/ingest/data/make_fixtures.py`` rewrites them all.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def mot(rows: list[str], header: list[str] | None = None, columns: str = "time\tpelvis_tx\tknee_angle_r") -> str:
    header = header if header is not None else ["Coordinates", "version=1", f"nRows={len(rows)}", "nColumns=3", "inDegrees=yes", "endheader"]
    return "\n".join(header + [columns] + rows) + "\n"


GOOD_ROWS = ["0.0\t0.50\t10.0", "0.1\t0.55\t20.0", "0.2\t0.60\t30.0", "0.3\t0.65\t40.0", "0.4\t0.70\t50.0"]

FIXTURES: dict[str, str] = {
    # ---- valid variants
    # line 1 name, 2 version, 3 nRows, 4 nColumns, 5 inDegrees, 6 endheader, 7 columns, 8.. rows
    "valid_v1.mot": mot(GOOD_ROWS),
    "valid_v3_space_keys.sto": "\n".join(
        ["COMAK Model Values", "inDegrees=yes", "nColumns 3", "nRows 5", "DataType=double", "version=3", "OpenSimVersion=4.1", "endheader", "time\tpelvis_tx\tknee_angle_r"]
        + GOOD_ROWS
    )
    + "\n",
    "valid_comma.sto": "\n".join(["version=1", "nRows=5", "nColumns=3", "inDegrees=yes", "endheader", "time,pelvis_tx,knee_angle_r"] + [r.replace("\t", ",") for r in GOOD_ROWS]) + "\n",
    "valid_spaces.mot": "\n".join(["Coordinates", "version=1", "nRows=5", "nColumns=3", "inDegrees=yes", "endheader", "time   pelvis_tx    knee_angle_r"] + ["   " + r.replace("\t", "    ") for r in GOOD_ROWS]) + "\n",
    "valid_trailing_fields.mot": "\n".join(
        [l + "\t\t\t" for l in ["walk_grf.mot", "version=1", "nRows=5", "nColumns=3", "inDegrees=yes", "endheader", "time\tpelvis_tx\tknee_angle_r"]] + [r + "\t\t" for r in GOOD_ROWS]
    )
    + "\n",
    "valid_state_paths.sto": "\n".join(
        ["states", "version=1", "nRows=5", "nColumns=4", "inDegrees=yes", "endheader", "time\t/jointset/ground_pelvis/pelvis_tx/value\t/jointset/knee_r/knee_angle_r/value\t/jointset/knee_r/knee_angle_r/speed"]
        + [r + "\t90.0" for r in GOOD_ROWS]
    )
    + "\n",
    "valid_no_counts.sto": "\n".join(["version=3", "inDegrees=no", "endheader", "time\tknee_angle_r"] + ["0\t0.1", "0.01\t0.2", "0.02\t0.3", "0.03\t0.4"]) + "\n",
    # ---- what OpenSim 4.6's Storage does with header inconsistencies (tests/ingest/test_opensim_cases.py)
    "legacy_no_counts.sto": "\n".join(["version=1", "inDegrees=no", "endheader", "time\tknee_angle_r"] + ["0\t0.1", "0.01\t0.2", "0.02\t0.3", "0.03\t0.4"]) + "\n",  # line 3 (column line 4)
    "legacy_no_ncolumns.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=5", "inDegrees=yes", "endheader"]),  # line 3
    "legacy_no_nrows.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nColumns=3", "inDegrees=yes", "endheader"]),  # line 3
    "nrows_below_rows.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=4", "nColumns=3", "inDegrees=yes", "endheader"]),  # line 3
    "ncolumns_mismatch_v3.sto": mot(GOOD_ROWS, ["Coordinates", "inDegrees=yes", "nColumns=40", "nRows=5", "DataType=double", "version=3", "endheader"]),
    "no_indegrees_no_version.mot": mot(GOOD_ROWS, ["Coordinates", "nRows=5", "nColumns=3", "endheader"]),  # degrees (SIMM .mot)
    "no_indegrees_no_version.sto": mot(GOOD_ROWS, ["Coordinates", "nRows=5", "nColumns=3", "endheader"]),  # radians
    "no_indegrees_v1.mot": mot(["0.0\t0.50\t0.1", "0.1\t0.55\t0.2", "0.2\t0.60\t0.3", "0.3\t0.65\t0.4", "0.4\t0.70\t0.5"],
                               ["Coordinates", "version=1", "nRows=5", "nColumns=3", "endheader"]),  # radians
    "indegrees_no_without_version.mot": mot(GOOD_ROWS, ["Coordinates", "nRows=5", "nColumns=3", "inDegrees=no", "endheader"]),  # degrees all the same
    "extra_columns.mot": mot(
        [r + f"\t{0.1 * i:.1f}\t{5.0 * i:.1f}" for i, r in enumerate(GOOD_ROWS)],
        ["Coordinates", "version=1", "nRows=5", "nColumns=5", "inDegrees=yes", "endheader"],
        columns="time\tpelvis_tx\tknee_angle_r\tRASI_x\tarm_flex_r",
    ),
    # ---- malformed storage files (problem at the line noted)
    "missing_endheader.mot": "\n".join(["Coordinates", "version=1", "nRows=5", "nColumns=3", "inDegrees=yes", "time\tpelvis_tx\tknee_angle_r"] + GOOD_ROWS) + "\n",
    "nrows_mismatch.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=6", "nColumns=3", "inDegrees=yes", "endheader"]),  # line 3
    "ncolumns_mismatch.sto": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=5", "nColumns=4", "inDegrees=yes", "endheader"]),  # line 4
    "non_numeric.mot": mot(GOOD_ROWS[:2] + ["0.2\tabc\t30.0"] + GOOD_ROWS[3:]),  # line 10, column 2
    "nan_cell.mot": mot(GOOD_ROWS[:3] + ["0.3\t0.65\tNaN"] + GOOD_ROWS[4:]),  # line 11, column 3
    "inf_cell.sto": mot(GOOD_ROWS[:1] + ["0.1\tinf\t20.0"] + GOOD_ROWS[2:]),  # line 9, column 2
    "empty_cell.mot": mot(GOOD_ROWS[:1] + ["0.1\t\t20.0"] + GOOD_ROWS[2:]),  # line 9, column 2
    "time_not_increasing.mot": mot(GOOD_ROWS[:3] + ["0.2\t0.65\t40.0"] + GOOD_ROWS[4:]),  # line 11, column 1
    "duplicated_columns.mot": mot(GOOD_ROWS, columns="time\tknee_angle_r\tknee_angle_r"),  # line 7, column 3
    "duplicated_after_normalise.sto": mot(GOOD_ROWS, columns="time\tknee_angle_r\t/jointset/knee_r/knee_angle_r/value"),  # line 7, column 3
    "too_few_rows.mot": mot(GOOD_ROWS[:3]),  # 3 rows < 4
    "ragged_row.mot": mot(GOOD_ROWS[:3] + ["0.3\t0.65\t40.0\t7.0"] + GOOD_ROWS[4:]),  # line 11
    "short_row.mot": mot(GOOD_ROWS[:4] + ["0.4\t0.70"]),  # line 12
    "bad_first_column.mot": mot(GOOD_ROWS, columns="frame\tpelvis_tx\tknee_angle_r"),  # line 7, column 1
    "bad_nrows_value.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=five", "nColumns=3", "inDegrees=yes", "endheader"]),  # line 3
    "bad_indegrees.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=5", "nColumns=3", "inDegrees=maybe", "endheader"]),  # line 5
    "datatype_vec3.sto": mot(GOOD_ROWS, ["markers", "version=3", "nRows=5", "nColumns=3", "DataType=Vec3", "endheader"]),  # line 5
    "duplicate_header_key.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=5", "nColumns=3", "nRows 5", "inDegrees=yes", "endheader"]),  # line 5
    "no_columns.sto": "\n".join(["Coordinates", "version=1", "endheader", "", ""]),  # line 3
    "empty_column_name.mot": mot(GOOD_ROWS, columns="time\t\tknee_angle_r"),  # line 7, column 2
    # ---- implausible units for load_trial (kinematics 0-0.4 s)
    "degrees_declared_radians.mot": mot(GOOD_ROWS, ["Coordinates", "version=1", "nRows=5", "nColumns=3", "inDegrees=no", "endheader"]),  # 50 'rad' at line 12
    "radians_declared_degrees.mot": mot(
        ["0.0\t0.50\t0.17", "0.1\t0.55\t0.35", "0.2\t0.60\t0.52", "0.3\t0.65\t0.70", "0.4\t0.70\t0.87"]
    ),  # inDegrees=yes at line 5
    "unknown_coordinate.mot": mot([r + "\t1.0" for r in GOOD_ROWS], ["Coordinates", "version=1", "nRows=5", "nColumns=4", "inDegrees=yes", "endheader"], columns="time\tpelvis_tx\tknee_angle_r\tbrace_angle_r"),  # line 7, column 4
}


def grf_text(time: np.ndarray, right: np.ndarray, left: np.ndarray) -> str:
    names = ["time"]
    for prefix in ("ground_force_", "1_ground_force_"):
        names += [prefix + s for s in ("vx", "vy", "vz", "px", "py", "pz")]
    names += ["ground_torque_x", "ground_torque_y", "ground_torque_z", "1_ground_torque_x", "1_ground_torque_y", "1_ground_torque_z"]
    rows = []
    for t, fr, fl in zip(time, right, left):
        values = [t, 0.1 * fr, fr, 0.0, 0.3, 0.0, 0.1, 0.1 * fl, fl, 0.0, 0.8, 0.0, -0.1, 0, 0, 0, 0, 0, 0]
        rows.append("\t".join(repr(float(v)) for v in values))
    # the OpenSim example GRF style: file name first, inDegrees=yes, trailing tabs on header lines
    header = [f"mini_grf.mot", "version=1", f"nRows={len(rows)}", f"nColumns={len(names)}", "inDegrees=yes", "endheader"]
    return "\n".join([h + "\t" * 3 for h in header] + ["\t".join(names)] + rows) + "\n"


def stance(time: np.ndarray, start: float, end: float, peak: float = 700.0) -> np.ndarray:
    """A half-sine vertical force (N) between ``start`` and ``end`` s."""
    inside = (time >= start) & (time <= end)
    return np.where(inside, peak * np.sin(np.pi * np.clip((time - start) / (end - start), 0, 1)), 0.0)


def external_loads_xml(datafile: str, *, force_identifier: str = "ground_force_v", disabled_left: bool = False) -> str:
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<ExternalLoads name="mini">
		<objects>
			<ExternalForce name="right">
				<applied_to_body>calcn_r</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>{force_identifier}</force_identifier>
				<point_identifier>ground_force_p</point_identifier>
				<torque_identifier>ground_torque_</torque_identifier>
			</ExternalForce>
			<ExternalForce name="left">
				<appliesForce>{'false' if disabled_left else 'true'}</appliesForce>
				<applied_to_body>calcn_l</applied_to_body>
				<force_expressed_in_body>ground</force_expressed_in_body>
				<point_expressed_in_body>ground</point_expressed_in_body>
				<force_identifier>1_ground_force_v</force_identifier>
				<point_identifier>1_ground_force_p</point_identifier>
				<torque_identifier>1_ground_torque_</torque_identifier>
			</ExternalForce>
		</objects>
		<groups />
		<datafile>{datafile}</datafile>
	</ExternalLoads>
</OpenSimDocument>
"""


def write_all() -> None:
    for name, text in FIXTURES.items():
        (HERE / name).write_text(text)
    # a mini trial: kinematics 0-0.4 s (valid_v1.mot), GRF 0-1.2 s at 100 Hz:
    # right stance 0.05-0.65 s and from 1.05 s on; left stance 0.55-1.15 s
    time = np.round(np.arange(121) * 0.01, 10)
    right = stance(time, 0.05, 0.65) + stance(time, 1.05, 1.65)
    left = stance(time, 0.55, 1.15)
    (HERE / "mini_grf.mot").write_text(grf_text(time, right, left))
    (HERE / "mini_grf.xml").write_text(external_loads_xml("mini_grf.mot"))
    (HERE / "backslash_grf.xml").write_text(external_loads_xml("..\\data\\mini_grf.mot"))  # written on Windows
    short = time <= 0.3  # ends before the kinematics do (0.4 s)
    (HERE / "short_grf.mot").write_text(grf_text(time[short], right[short], left[short]))
    (HERE / "short_grf.xml").write_text(external_loads_xml("short_grf.mot"))
    (HERE / "missing_column.xml").write_text(external_loads_xml("mini_grf.mot", force_identifier="ground_force_q"))  # line 9
    (HERE / "disabled_left.xml").write_text(external_loads_xml("mini_grf.mot", disabled_left=True))
    (HERE / "missing_datafile.xml").write_text(external_loads_xml("no_such_grf.mot"))  # line 24
    malformed = external_loads_xml("mini_grf.mot").replace("</applied_to_body>", "</applied_to_bod>", 1)
    (HERE / "malformed.xml").write_text(malformed)  # line 6
    (HERE / "opensim3_disabled.xml").write_text(
        """<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="20302">
	<ExternalLoads name="Ex2">
		<objects>
			<ExternalForce name="right">
				<isDisabled> false </isDisabled>
				<applied_to_body> calcn_r </applied_to_body>
				<force_expressed_in_body> ground </force_expressed_in_body>
				<point_expressed_in_body> ground </point_expressed_in_body>
				<force_identifier> ground_force_v </force_identifier>
				<point_identifier> ground_force_p </point_identifier>
				<torque_identifier> ground_torque_ </torque_identifier>
				<data_source_name> Unassigned </data_source_name>
			</ExternalForce>
			<ExternalForce name="left">
				<isDisabled> true </isDisabled>
				<applied_to_body> calcn_l </applied_to_body>
				<force_identifier> 1_ground_force_v </force_identifier>
				<data_source_name> Unassigned </data_source_name>
			</ExternalForce>
		</objects>
		<groups/>
		<datafile> mini_grf.mot </datafile>
</ExternalLoads>
</OpenSimDocument>
"""
    )
    (HERE / "setup_bad_time_range.xml").write_text(
        """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<InverseDynamicsTool name="bad">
		<results_directory>results</results_directory>
		<input_directory>inputs</input_directory>
		<model_file>model.osim</model_file>
		<time_range> 0.4 </time_range>
		<coordinates_file>ik.mot</coordinates_file>
	</InverseDynamicsTool>
</OpenSimDocument>
"""
    )  # line 7
    (HERE / "setup_input_directory.xml").write_text(
        """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
	<InverseDynamicsTool name="dirs">
		<results_directory>results</results_directory>
		<input_directory>inputs</input_directory>
		<model_file>model.osim</model_file>
		<time_range>0 1</time_range>
		<forces_to_exclude>Muscles Actuators</forces_to_exclude>
		<external_loads_file>grf.xml</external_loads_file>
		<coordinates_file>ik.mot</coordinates_file>
		<lowpass_cutoff_frequency_for_coordinates>-1</lowpass_cutoff_frequency_for_coordinates>
		<output_gen_force_file>id.sto</output_gen_force_file>
	</InverseDynamicsTool>
</OpenSimDocument>
"""
    )
    (HERE / "not_utf8.mot").write_bytes(mot(GOOD_ROWS).encode().replace(b"0.55", b"0.\xff5"))  # line 9


if __name__ == "__main__":
    write_all()
