"""Build the shipped models ``models/subject01`` and ``models/lenhart2015``.

Run from the repository root (needs ``vtk`` to read .vtp, and the source repositories listed
in ``models/LICENSES.md`` under ``$UNLOADER_SOURCES``, default ``/work/shared/datasets``)::

    python models/make_models.py

What it does, per model: import the .osim from ``datasets/`` (``pipeline.model.urdf``),
convert and decimate the meshes to binary STL under ``<model>/meshes/``, attach the
MR-derived lenhart2015 knee surfaces, and write the ``knee`` section of the sidecar.

Registration of the MR knee meshes (given in lenhart2015's femur_distal_r / tibia_proximal_r
/ patella_r frames, metres; those frames are lenhart2015's knee_r joint frames):

- lenhart2015 right knee: as given, on those bodies.
- every other knee (lenhart2015's left, both of subject01): the importer's generic
  registration, :func:`pipeline.model.meshes.knee_mesh_geometry` — mirrored z → −z for a left
  knee, isotropic scale s = L / L_lenhart with L the femur length (hip centre to knee centre at
  zero coordinates: 0.4541 m for subject01, 0.3742 m for lenhart2015), placed with the knee
  frame (found from the model's structure, :mod:`pipeline.model.knee`) on the tibia and where
  that frame sits on the femur at extension, so at full extension the femur and tibia surfaces
  sit as they do in lenhart2015 at zero knee DOFs.

Knees without their own adduction coordinate (subject01's two, lenhart2015's left) get an added
DOF ``knee_adduction_<side>``: a revolute joint about the knee frame's antero-posterior axis ζ
through the knee reference point, inserted between the knee's motion and the tibia; it is 0
unless a trial prescribes it, so the dynamics stay the OpenSim model's.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np

from pipeline.model.knee import find_knees
from pipeline.model.meshes import decimate, knee_mesh_geometry, read_mesh
from pipeline.model.osim import Pose, read_osim
from pipeline.model.urdf import AddedDof, build_chain, convert_osim_meshes, sidecar_dict, write_model

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
SOURCES = Path(os.environ.get("UNLOADER_SOURCES", "/work/shared/datasets"))
GENERIC = SOURCES / "opensim-models/Geometry"
JAM_GEOM = SOURCES / "opensim-jam/models/lenhart2015/Geometry"
JAM_MR = SOURCES / "opensim-jam/opensim-jam-release/examples/visualize_kinematics/inputs/Geometry"
MR = {
    "femur_subchondral": JAM_MR / "lenhart2015-R-femur-subchondral-bone.stl",
    "tibia_subchondral": JAM_MR / "lenhart2015-R-tibia-subchondral-bone.stl",
    "tibia_cartilage": JAM_GEOM / "lenhart2015-R-tibia-cartilage.stl",
    "fibula_bone": JAM_GEOM / "lenhart2015-R-fibula-bone.stl",
    "patella_bone": JAM_GEOM / "lenhart2015-R-patella-bone.stl",
    "patella_cartilage": JAM_GEOM / "lenhart2015-R-patella-cartilage.stl",
    "tibia_bone": SOURCES / "jam-resources/models/knee_healthy/lenhart2015/Geometry/lenhart2015-R-tibia-bone.stl",
}
DISPLAY_FACES = 6000  # decimation target for display meshes


def convert(src: Path, dest: Path, max_faces: int | None) -> None:
    mesh = read_mesh(src)
    if max_faces:
        mesh = decimate(mesh, max_faces)
    dest.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(dest, file_type="stl")


def osim_visuals(model, name: str, search: list[Path]) -> dict:
    """Convert every .osim mesh found in ``search``; map the .osim file name to its URI."""
    aliases = {"fibula.vtp": "fibula_r.vtp"}  # Gait2354 names the right fibula 'fibula.vtp'
    return convert_osim_meshes(model, search, MODELS / name / "meshes", f"package://{name}/meshes/",
                               max_faces=DISPLAY_FACES, aliases=aliases)


def mr_meshes(name: str, scale: float, femur_pose: Pose, tibia_pose: Pose, patella: bool) -> dict:
    """Visual + collision entries for the MR knee surfaces, per body role."""
    uri = {}
    for key, src in MR.items():
        if (key.startswith("patella") or key == "tibia_bone") and not patella:
            continue  # subject01 has no patella body and keeps its generic tibia
        full = key.endswith("subchondral")  # collision surfaces keep their resolution
        convert(src, MODELS / name / "meshes" / f"lenhart2015_{key}.stl", None if full else DISPLAY_FACES)
        uri[key] = f"package://{name}/meshes/lenhart2015_{key}.stl"
    s = np.full(3, scale)
    femur = {"visual": [(uri["femur_subchondral"], s, femur_pose)],
             "collision": [(uri["femur_subchondral"], s, femur_pose)]}
    tibia_keys = ("tibia_subchondral", "tibia_cartilage", "fibula_bone") + (("tibia_bone",) if patella else ())
    tibia = {"visual": [(uri[k], s, tibia_pose) for k in tibia_keys],
             "collision": [(uri["tibia_subchondral"], s, tibia_pose)]}
    out = {"femur": femur, "tibia": tibia}
    if patella:
        out["patella"] = {"visual": [(uri[k], s, Pose.identity()) for k in ("patella_bone", "patella_cartilage")]}
    return out


def added_adduction(model, name: str, sides) -> list[AddedDof]:
    """``knee_adduction_<side>`` about ζ through the knee reference point of each knee in ``sides``."""
    knees = find_knees(sidecar_dict(model, build_chain(model), name))
    return [AddedDof(f"knee_adduction_{side}", knees[side]["joint_name"], tuple(knees[side]["axes_in_tibia"][0]),
                     tuple(knees[side]["reference_point_in_tibia"]),
                     doc="knee frontal-plane rotation about the knee frame's antero-posterior axis through the "
                         "knee reference point; not in the .osim: 0 unless prescribed") for side in sides]


def merge(*geometries: dict) -> dict:
    out: dict = {}
    for geometry in geometries:
        for body, items in geometry.items():
            entry = out.setdefault(body, {"visual": [], "collision": []})
            for kind in ("visual", "collision"):
                entry[kind].extend(items.get(kind, []))
    return out


def knee_meshes(model, name: str, added, sides) -> dict:
    sidecar = sidecar_dict(model, build_chain(model, added=added), name)
    return knee_mesh_geometry(sidecar, MODELS / name / "meshes", f"package://{name}/meshes/",
                              source_dir=MODELS / "lenhart2015" / "meshes", sides=sides)


def build_lenhart() -> float:
    name = "lenhart2015"
    shutil.rmtree(MODELS / name, ignore_errors=True)
    model = read_osim(ROOT / "datasets/lenhart2015/lenhart2015.osim")
    weld = next(j for j in model.joints if j.name == "femur_femur_distal_r")
    femur_length = float(np.linalg.norm(weld.parent_offset.p))
    for body in model.bodies:  # the MR meshes come from mr_meshes (with collision geometry)
        body.meshes = [m for m in body.meshes if not m.file.startswith("lenhart2015-R-")]
    mesh_map = osim_visuals(model, name, [JAM_GEOM])
    geometry = mr_meshes(name, 1.0, Pose.identity(), Pose.identity(), patella=True)
    # Generic femur shaft (the MR full femur is not available), scaled by femur length.
    generic_scale = femur_length / 0.396  # Gait2354 unscaled femur length, m
    convert(GENERIC / "femur_r.vtp", MODELS / name / "meshes/generic_femur_r.stl", DISPLAY_FACES)
    shaft = (f"package://{name}/meshes/generic_femur_r.stl", np.full(3, generic_scale), Pose.identity())
    extra_geometry = {"femur_distal_r": geometry["femur"], "tibia_proximal_r": geometry["tibia"],
                      "patella_r": geometry["patella"], "femur_r": {"visual": [shaft]}}
    added = added_adduction(model, name, ("l",))
    left = knee_meshes(model, name, added, ("l",))
    write_model(model, MODELS / name, name, mesh_map=mesh_map, geometry=merge(extra_geometry, left), added=added,
                extra={"knee_meshes": "right: MR meshes as given by OpenSim-JAM, in femur_distal_r / tibia_proximal_r "
                                      "/ patella_r frames; left: mirrored, pipeline.model.meshes.knee_mesh_geometry"})
    return femur_length


def build_subject01() -> None:
    name = "subject01"
    shutil.rmtree(MODELS / name, ignore_errors=True)
    model = read_osim(ROOT / "datasets/subject01/subject01_simbody.osim")
    mesh_map = osim_visuals(model, name, [GENERIC])  # every body's display mesh (both legs, pelvis, torso)
    added = added_adduction(model, name, ("r", "l"))
    write_model(model, MODELS / name, name, mesh_map=mesh_map, added=added,
                geometry=knee_meshes(model, name, added, ("r", "l")),
                extra={"knee_meshes": "lenhart2015 MR meshes, pipeline.model.meshes.knee_mesh_geometry (scaled by "
                                      "femur length, mirrored for the left knee)"})


def main() -> None:
    build_lenhart()
    build_subject01()


if __name__ == "__main__":
    main()
