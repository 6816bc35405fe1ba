"""Make the shipped DM files: OpenSim 4.6 inverse kinematics of DM_ngait_og1 on DM.osim.

Run once, from the repository root, with the ``opensim`` package installed::

    python datasets/grand_challenge_dm/make_ik.py /path/to/jam-resources/models/knee_tka/grand_challenge/DM

Knee Grand Challenge subject DM (instrumented TKA, OpenSim-JAM model, Apache-2.0; see LICENSE and
PROVENANCE.md here). DM.osim holds OpenSim-JAM force components (Blankevoort1991Ligament,
Smith2018ArticularContactForce, Smith2018ContactMesh) that stock OpenSim cannot load: this script
writes a copy without them (``DM_no_jam.osim``, only to run OpenSim's IK; the pipeline reads the
original ``DM.osim``), then runs OpenSim's InverseKinematicsTool on the ``DM_ngait_og1`` markers
with every model marker the .trc has at weight 1 (markers written as zeros, i.e. missing, as NaN). The implanted knee's secondary coordinates
(knee adduction, rotation, translations) and the patellofemoral coordinates are locked at the
model's defaults, as markers on thigh and shank cannot resolve them (OpenSim-JAM's own workflow
leaves them to COMAK). Writes ``DM_ngait_og1_ik.mot`` and copies the GRF, external loads and
model beside this script.
"""

from __future__ import annotations

import shutil
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent
JAM_TAGS = ("Blankevoort1991Ligament", "Smith2018ArticularContactForce", "Smith2018ContactMesh")
LOCKED = ("knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r", "knee_tz_r",
          "pf_flex_r", "pf_rot_r", "pf_tilt_r", "pf_tx_r", "pf_ty_r", "pf_tz_r")


def strip_jam(src: Path, dst: Path) -> None:
    """A copy of ``src`` without the OpenSim-JAM components, the listed coordinates locked."""
    tree = ET.parse(src)
    for parent in tree.getroot().iter():
        for child in list(parent):
            if child.tag in JAM_TAGS:
                parent.remove(child)
    for coordinate in tree.getroot().iter("Coordinate"):
        if coordinate.get("name") in LOCKED:
            coordinate.find("locked").text = "true"
    tree.write(dst, encoding="UTF-8", xml_declaration=True)


def missing_as_nan(src: Path, dst: Path) -> None:
    """A copy of the .trc with markers at exactly (0, 0, 0) written NaN: the Grand Challenge
    files write a marker missing in a frame (and markers never recorded) as zeros, which IK
    would fit as a marker at the lab origin; OpenSim's IK skips a NaN marker in that frame."""
    lines = src.read_text().splitlines()
    out = lines[:5]
    for line in lines[5:]:
        cells = line.split("\t")
        for k in range(2, len(cells) - 2, 3):
            if all(c.strip() and float(c) == 0.0 for c in cells[k:k + 3]):
                cells[k:k + 3] = ["NaN"] * 3
        out.append("\t".join(cells))
    dst.write_text("\n".join(out) + "\n")


def run_ik(model_file: Path, trc: Path, out: Path) -> None:
    import opensim

    model = opensim.Model(str(model_file))
    markers = opensim.MarkerData(str(trc))
    listed = markers.getMarkerNames()
    names = {listed.get(k) for k in range(listed.getSize())}
    tool = opensim.InverseKinematicsTool()
    tool.setModel(model)
    tool.setMarkerDataFileName(str(trc))
    tasks = tool.getIKTaskSet()
    for k in range(model.getMarkerSet().getSize()):
        name = model.getMarkerSet().get(k).getName()
        if name in names:
            task = opensim.IKMarkerTask()
            task.setName(name)
            task.setWeight(1.0)
            tasks.cloneAndAppend(task)
    tool.setStartTime(markers.getStartFrameTime())
    tool.setEndTime(markers.getLastFrameTime())
    tool.setOutputMotionFileName(str(out))
    tool.set_report_errors(False)
    tool.run()


def main(source: Path) -> None:
    motion = source / "experimental_data" / "motion_analysis"
    strip_jam(source / "DM.osim", HERE / "DM_no_jam.osim")
    missing_as_nan(motion / "DM_ngait_og1_new.trc", HERE / "markers_nan.trc")
    run_ik(HERE / "DM_no_jam.osim", HERE / "markers_nan.trc", HERE / "DM_ngait_og1_ik.mot")
    (HERE / "DM_no_jam.osim").unlink()
    (HERE / "markers_nan.trc").unlink()
    shutil.copy(source / "DM.osim", HERE / "DM.osim")
    for name in ("DM_ngait_og1_grf.sto", "DM_ngait_og1_external_loads.xml"):
        shutil.copy(motion / name, HERE / name)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
