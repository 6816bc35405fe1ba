"""Bone meshes: conversion for shipping, and femur–tibia closest points for the contact stage.

Conversion (build time only, see ``models/make_models.py``): OpenSim's ``.vtp`` meshes are
read with ``vtk`` (an optional build dependency, imported lazily), MR-derived ``.stl`` with
``trimesh``; large meshes are decimated with ``fast_simplification`` for display, and written
as binary STL.

Contact geometry: the shipped models carry, as *collision* geometry, the MR-derived femur
subchondral bone surface (on the femur) and the tibia subchondral bone surface (on the
tibia) of the lenhart2015 knee; subject01 and every imported .osim carry the same meshes on
both knees, scaled isotropically by the ratio of femur lengths and mirrored for the left knee
(:func:`knee_mesh_geometry`, ``models/LICENSES.md``). For a left knee the medial condyle lies
at ξ > 0 (ξ points to the subject's right): the split uses ξ·lateral_sign. :func:`condyle_contact_points` splits
the femur surface into its medial and lateral condyles by the sign of ξ (the knee frame's
medio-lateral coordinate) and returns, per frame, each condyle's closest point to the tibial
surface (``coal.distance`` on BVH models) and, where they intersect, an approximate overlap.
On lenhart2015's overground_17 kinematics the subchondral surfaces are 2.7/3.5 mm apart
(medial/lateral) at zero knee DOFs (the cartilage) but intersect by up to ≈ 1.3 mm in stance.

Example
-------
>>> import trimesh
>>> box = trimesh.creation.box((1.0, 1.0, 1.0))
>>> len(decimate(box, 100).faces) <= 12
True
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from pipeline.errors import UnloaderError


def read_vtp(path: str | Path) -> trimesh.Trimesh:
    """Read a VTK PolyData (.vtp) surface as triangles (polygons are triangulated)."""
    try:
        import vtk  # build-time only
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise UnloaderError("reading .vtp needs the 'vtk' package (pip install vtk)", file=path) from err
    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    tri = vtk.vtkTriangleFilter()
    tri.SetInputData(reader.GetOutput())
    tri.Update()
    poly = tri.GetOutput()
    points = np.array([poly.GetPoint(i) for i in range(poly.GetNumberOfPoints())])
    cells = poly.GetPolys()
    ids = vtk.vtkIdList()
    faces = []
    cells.InitTraversal()
    while cells.GetNextCell(ids):
        faces.append([ids.GetId(k) for k in range(ids.GetNumberOfIds())])
    if not len(points) or not faces:
        raise UnloaderError("mesh has no triangles", file=path)
    return trimesh.Trimesh(points, np.array(faces), process=True)


def read_mesh(path: str | Path) -> trimesh.Trimesh:
    """Read .vtp (vtk) or .stl/.obj/.ply (trimesh) as one triangle mesh, units unchanged."""
    path = Path(path)
    if not path.is_file():
        raise UnloaderError("mesh file not found", file=path)
    if path.suffix.lower() == ".vtp":
        return read_vtp(path)
    mesh = trimesh.load(path, force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or not len(mesh.faces):
        raise UnloaderError("not a triangle mesh", file=path)
    return mesh


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """Quadric decimation to at most ``max_faces`` triangles (unchanged if already smaller)."""
    if len(mesh.faces) <= max_faces:
        return mesh
    import fast_simplification

    reduction = 1.0 - max_faces / len(mesh.faces)
    points, faces = fast_simplification.simplify(np.asarray(mesh.vertices, np.float32),
                                                 np.asarray(mesh.faces, np.int32), target_reduction=reduction)
    return trimesh.Trimesh(points.astype(float), faces, process=True)


# The MR-derived knee surfaces of lenhart2015 (OpenSim-JAM), in its knee frame at zero knee DOFs:
# lenhart2015's knee_r frames coincide with femur_distal_r / tibia_proximal_r, whose axes are the
# OpenSim segment axes (x anterior, y proximal, z right). Collision = the contact surfaces.
KNEE_MESHES = {  # key: (role, collision?)
    "femur_subchondral": ("femur", True),
    "tibia_subchondral": ("tibia", True),
    "tibia_cartilage": ("tibia", False),
    "fibula_bone": ("tibia", False),
}
LENHART_FEMUR_LENGTH = 0.3742244450090771  # m, |femur_femur_distal_r offset| in lenhart2015.osim


def mirrored(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh mirrored across the sagittal plane (z → −z), faces re-wound so normals stay outward."""
    vertices = np.asarray(mesh.vertices, float) * [1.0, 1.0, -1.0]
    return trimesh.Trimesh(vertices, np.asarray(mesh.faces)[:, ::-1], process=False)


def knee_mesh_geometry(sidecar: dict, out_dir: str | Path, uri_prefix: str, *, source_dir: str | Path | None = None,
                       sides=("r", "l")) -> dict:
    """The lenhart2015 MR knee surfaces registered on every knee of a model (both sides).

    For each knee found by :func:`pipeline.model.knee.find_knees`: the surfaces (right knee
    data) are mirrored z → −z for a left knee, written to ``out_dir/knee_<key>_<side>.stl``,
    scaled isotropically by s = femur length / lenhart2015's 0.3742 m (hip centre to knee centre
    at zero coordinates), and placed with the knee frame (ζ η ξ at the knee reference point) on
    the tibia, and on the femur where that frame sits at zero coordinates (knee extended), so at
    extension the surfaces meet as they do in lenhart2015 at zero knee DOFs. Returns
    ``{body: {"visual": [...], "collision": [...]}}`` entries for :func:`pipeline.model.urdf.write_model`
    (the femoral and tibial subchondral surfaces are visual and collision, the tibial cartilage
    and fibula visual only). Sources: ``models/lenhart2015/meshes/lenhart2015_<key>.stl``.
    """
    from pipeline.model.knee import femur_length, find_knees, tibia_in_femur
    from pipeline.model.osim import Pose

    source_dir = Path(source_dir) if source_dir is not None else _lenhart_mesh_dir()
    out_dir = Path(out_dir)
    knees = find_knees(sidecar)
    geometry: dict = {}
    for side in sides:
        if side not in knees:
            continue
        knee = knees[side]
        scale = np.full(3, femur_length(sidecar, knee) / LENHART_FEMUR_LENGTH)
        in_tibia = Pose(np.asarray(knee["axes_in_tibia"], float).T, np.asarray(knee["reference_point_in_tibia"], float))
        R_ft, p_ft = tibia_in_femur(sidecar, knee)
        poses = {"tibia": in_tibia, "femur": Pose(R_ft, p_ft) @ in_tibia}
        bodies = {"tibia": knee["tibia_body"], "femur": knee["femur_body"]}
        for key, (role, collision) in KNEE_MESHES.items():
            source = source_dir / f"lenhart2015_{key}.stl"
            if not source.is_file():
                continue
            mesh = trimesh.load(source, force="mesh")
            mesh = mirrored(mesh) if side == "l" else mesh
            out_dir.mkdir(parents=True, exist_ok=True)
            filename = f"knee_{key}_{side}.stl"
            mesh.export(out_dir / filename, file_type="stl")
            entry = (uri_prefix + filename, scale, poses[role])
            items = geometry.setdefault(bodies[role], {"visual": [], "collision": []})
            items["visual"].append(entry)
            if collision:
                items["collision"].append(entry)
    return geometry


def _lenhart_mesh_dir() -> Path:
    from pipeline.paths import data_dir

    return data_dir("models") / "lenhart2015" / "meshes"


def bvh(vertices: np.ndarray, faces: np.ndarray):
    """A coal BVH (OBBRSS) of a triangle mesh, vertices in metres."""
    import coal

    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(vertices))
    model.addVertices(np.ascontiguousarray(vertices, dtype=float))
    model.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    model.endModel()
    return model


@dataclass
class CondyleGeometry:
    """BVHs of the medial and lateral femoral condyles and of the tibial surface, each in
    the frame of the Pinocchio joint that carries it (``femur_joint``, ``tibia_joint``)."""

    medial: object
    lateral: object
    tibia: object
    femur_joint: int
    tibia_joint: int


def _collision_mesh(kmodel, label: str):
    """The collision mesh ``label`` of the braced knee: on its femur or tibia body's joint
    (a model carries both knees' surfaces)."""
    gm = kmodel.collision_model
    if gm is None:
        raise UnloaderError(f"model {kmodel.name!r} was loaded without geometry")
    matches = [obj for obj in gm.geometryObjects if label in obj.name or label in Path(obj.meshPath).name]
    knee = kmodel.knee
    if knee is not None:
        joints = {kmodel.model.frames[kmodel.body_frame(b)].parentJoint for b in (knee.femur_body, knee.tibia_body)}
        matches = [obj for obj in matches if obj.parentJoint in joints]
    if matches:
        return matches[0]
    side = "" if knee is None else f" for its {'right' if knee.lateral_sign > 0 else 'left'} knee"
    raise UnloaderError(f"model {kmodel.name!r} has no collision mesh {label!r}{side}")


def _mesh_arrays(obj) -> tuple[np.ndarray, np.ndarray, object]:
    """Vertices (m) in the object's parent *joint* frame, faces, and that joint's id."""
    mesh = trimesh.load(obj.meshPath, force="mesh")
    vertices = np.asarray(mesh.vertices) * np.asarray(obj.meshScale)
    placement = obj.placement
    vertices = vertices @ placement.rotation.T + placement.translation
    return vertices, np.asarray(mesh.faces), obj.parentJoint


def condyle_geometry(kmodel) -> CondyleGeometry:
    """Split the femur articular surface into condyles (ξ < 0 medial for the right knee)."""
    fem_v, fem_f, fem_frame = _mesh_arrays(_collision_mesh(kmodel, "femur_subchondral"))
    tib_v, tib_f, tib_frame = _mesh_arrays(_collision_mesh(kmodel, "tibia_subchondral"))
    knee = kmodel.knee
    # ξ of each femur triangle centre in the knee frame, at the model's default pose.
    import pinocchio as pin

    data = kmodel.data()
    pin.framesForwardKinematics(kmodel.model, data, kmodel.default_configuration())
    femur_in_knee = data.oMf[kmodel.knee_frame_id].inverse() * data.oMi[fem_frame]
    centres = fem_v[fem_f].mean(axis=1) @ femur_in_knee.rotation.T + femur_in_knee.translation
    medial = centres[:, 2] * knee.lateral_sign < 0
    return CondyleGeometry(bvh(fem_v, fem_f[medial]), bvh(fem_v, fem_f[~medial]), bvh(tib_v, tib_f),
                           fem_frame, tib_frame)


def condyle_contact_points(kmodel, q, geometry: CondyleGeometry | None = None):
    """Per frame, the point of each femoral condyle closest to the tibial surface, in ground.

    ``q`` (N, nq) Pinocchio configurations (``KneeBraceModel.configuration``). Returns
    ``(medial, lateral)``, each a dict of arrays: ``femur_point`` (N, 3), ``tibia_point``
    (N, 3) in ground (m), ``distance`` (N,) m, ≥ 0 (0 when the surfaces intersect: coal
    gives no signed distance between two meshes), and ``penetration`` (N,) m, ≥ 0: when
    they intersect, the largest triangle-pair penetration depth from ``coal.collide``
    (an approximation of the overlap; 0 otherwise).

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> km = load_model("lenhart2015")
    >>> medial, lateral = condyle_contact_points(km, km.default_configuration()[None])
    >>> bool(0.001 < medial["distance"][0] < 0.005)  # about the cartilage thickness at zero knee DOFs
    True
    """
    import coal
    import pinocchio as pin

    geometry = geometry or condyle_geometry(kmodel)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    data = kmodel.data()
    keys = ("femur_point", "tibia_point")
    out = {side: {**{k: np.zeros((len(q), 3)) for k in keys}, "distance": np.zeros(len(q)),
                  "penetration": np.zeros(len(q))} for side in ("medial", "lateral")}
    request = coal.DistanceRequest()
    collision_request = coal.CollisionRequest()
    collision_request.num_max_contacts = 10000
    for k, qk in enumerate(q):
        pin.forwardKinematics(kmodel.model, data, qk)
        Mf, Mt = data.oMi[geometry.femur_joint], data.oMi[geometry.tibia_joint]
        tf_f = coal.Transform3s(Mf.rotation, Mf.translation)
        tf_t = coal.Transform3s(Mt.rotation, Mt.translation)
        for side, condyle in (("medial", geometry.medial), ("lateral", geometry.lateral)):
            result = coal.DistanceResult()
            distance = coal.distance(condyle, tf_f, geometry.tibia, tf_t, request, result)
            out[side]["distance"][k] = max(distance, 0.0)
            out[side]["femur_point"][k] = result.getNearestPoint1()
            out[side]["tibia_point"][k] = result.getNearestPoint2()
            if distance <= 0.0:
                contacts = coal.CollisionResult()
                n = coal.collide(condyle, tf_f, geometry.tibia, tf_t, collision_request, contacts)
                depths = [abs(contacts.getContact(i).penetration_depth) for i in range(n)]
                out[side]["penetration"][k] = max(depths, default=0.0)
    return out["medial"], out["lateral"]
