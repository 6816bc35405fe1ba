"""Mesh-based contact arms: per subject and per frame, from the MR-derived femur and tibia surfaces.

Physics (issue #5, "Contact arms"). The medial/lateral split of the knee load
(:func:`pipeline.contact.distribute`) needs the arms r_MA, r_LA (m): the medio-lateral offsets
of the medial and lateral contact points from the knee reference point. Instead of the fixed
40 mm intercondylar distance, they are found here per frame from the subchondral bone
surfaces the shipped models carry as collision geometry (lenhart2015: its own MR meshes;
subject01: the same meshes scaled by the femur-length ratio, see ``models/LICENSES.md``).

Per frame, with the tibia fixed and the femur placed by the model's kinematics:

1. **Condyles.** The femur surface is split once into the medial and lateral condyle by the
   sign of ξ (the knee frame's medio-lateral coordinate, +ξ = subject's right) of each vertex
   (triangle centre for the BVHs) at the model's default pose: ξ·lateral_sign < 0 is medial.
   This is the split of :func:`pipeline.model.meshes.condyle_geometry`.
2. **Gap field.** For every tibial-plateau vertex p, the gap to the femur is the distance along
   the outward normal n of the nearest femur vertex v: ``g = (p − v)·n`` (m, negative where the
   surfaces intersect); p belongs to the condyle of v. Nearest vertices: a
   ``scipy.spatial.cKDTree`` query on a few frames, and a compiled descent on the femur mesh
   from the previous frame's nearest vertex on the others (:func:`gap_field`; the same
   vertices, to 0.01 % of the points, as the query on every frame).
3. **Contact point** (``point = "patch"``, default). An elastic-foundation centre of pressure:
   the femur is imagined to approach each compartment by ``band_m`` (1 mm, the order of the
   loaded cartilage approach, see docs/contact_parameters.md) beyond first touch; the pressure
   is proportional to the local overlap ``max(0, g_min + band − g)``, so the contact point is
   the overlap-and-area-weighted centroid of the plateau vertices. Where the surfaces already
   intersect (g_min < 0) the same formula gives the centroid of the penetration region around
   the deepest points. As ``band → 0`` it tends to the closest point.
   ``point = "closest"``: the closest point of each condyle on the tibial surface from
   ``coal.distance``, or, when the meshes intersect (coal's distance is 0), the
   depth-weighted centroid of the ``coal.collide`` contact points. On the shipped trials the
   single closest point jumps between distant plateau locations from frame to frame (nearly
   conforming surfaces: the lateral point of lenhart2015 jumps between ξ ≈ 12 and 31 mm), so the
   patch centroid is the default.
4. **Method per frame.** ``coal.distance`` of each condyle to the tibia (exact, on BVHs):
   ``'distance'`` when both condyles are separated from the plateau (the cartilage gap),
   ``'penetration'`` when either intersects.
5. **Arms.** The contact points, in the tibia's knee frame (origin = reference point, axes
   ζ, η, ξ), projected on the medio-lateral axis: r_MA = −ξ_M·s, r_LA = +ξ_L·s with
   s = lateral_sign (:func:`pipeline.contact.arms_from_contact_points`).

Band. 1 mm is the order of the loaded cartilage approach (docs/contact_parameters.md) and gives
patches of the size of OpenSim-JAM's contact areas on the same trial (gait-cycle means,
lenhart2015 meshes: 254/158 mm² medial/lateral; JAM's smith2019 knee: 296/173 mm²). Against JAM's medial share (smith2019
knee, same overground_17 trial) the mesh arms remove the fixed 40-mm arms' bias (mean error +0.2 %
vs −4.8 %) but not the frame-to-frame scatter (RMS 7.2 % vs 5.2 %); a 3-mm band gives RMS 3.7 %
with patches 2.2-2.7 times JAM's area (tests/contact/test_contact_arms.py).

Cost (measured on the shipped trials, 2 shared CPUs): geometry 60-90 ms once per model and
process (read from the URDF, :func:`knee_arm_geometry`); per trial 20-70 ms for 73-380
frames and 0.16-0.27 s for 1,350 frames at 1000 Hz (rajagopal_walk), against 0.3-1.4 s and
8.7 s for the k-d tree on every frame and 0.5-14 s with the coal queries too, which the run
path skips (they serve only ``point = 'closest'`` and the diagnostics ``distance``/``method``).
``frame_step`` trades accuracy for time (see :func:`mesh_contact_arms`).

Limits: the subchondral surfaces are bone, not cartilage (no cartilage thickness map), and the
arms are kinematic (where the surfaces are closest), not the output of a contact-force model;
subject01's meshes are the lenhart2015 knee scaled ×1.21 and registered only at knee_angle_r = 0
of its planar Gait2354 knee (its intercondylar distance, ~53 mm, follows from that scaling).

Example
-------
>>> from pipeline.model import load_model
>>> km = load_model("lenhart2015")
>>> arms = mesh_contact_arms(km, km.default_configuration()[None])
>>> bool(0.015 < arms.r_MA[0] < 0.030 and 0.015 < arms.r_LA[0] < 0.030), str(arms.method[0])
(True, 'distance')
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from pipeline.contact import arms_from_contact_points
from pipeline.errors import UnloaderError

SOURCE = "mesh-based arms (coal)"
DEFAULT_BAND_M = 1.0e-3  # m, approach beyond first touch of the elastic-foundation patch

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------- geometry


@dataclass
class ArmGeometry:
    """Static geometry of the arms: femur and tibia surfaces, each in its own joint frame (m).

    ``femur_medial`` (n_femur_vertices,) bool: the condyle split. ``knee_in_tibia`` (4, 4): the
    knee frame's pose in the tibia joint frame. ``medial_bvh``/``lateral_bvh``/``tibia_bvh``:
    coal BVHs of the condyles and the plateau, built on first use (:meth:`with_bvhs`) from
    ``femur_faces`` (split by ``femur_medial_faces``) and ``tibia_faces``. ``edge_m`` m: off-edge
    threshold of :func:`gap_field`.
    """

    femur_vertices: np.ndarray
    femur_normals: np.ndarray
    femur_medial: np.ndarray
    tibia_vertices: np.ndarray
    tibia_areas: np.ndarray
    knee_in_tibia: np.ndarray
    lateral_sign: float
    medial_bvh: object = None
    lateral_bvh: object = None
    tibia_bvh: object = None
    edge_m: float = 2.0e-3
    femur_tree: cKDTree = field(repr=False, default=None)
    femur_joint: int | None = None
    tibia_joint: int | None = None
    femur_faces: np.ndarray | None = field(repr=False, default=None)
    femur_medial_faces: np.ndarray | None = field(repr=False, default=None)
    tibia_faces: np.ndarray | None = field(repr=False, default=None)
    _adjacency: tuple | None = field(repr=False, default=None)

    def __post_init__(self):
        if self.femur_tree is None:
            self.femur_tree = cKDTree(self.femur_vertices, leafsize=32)  # leafsize: fastest measured

    def with_bvhs(self) -> "ArmGeometry":
        """Itself, with the coal BVHs of the condyles and the plateau built (on first use: only
        the coal queries need them, ~20 ms per model)."""
        if self.medial_bvh is None:
            from pipeline.model.meshes import bvh

            faces, medial = self.femur_faces, self.femur_medial_faces
            if faces is None or medial is None or self.tibia_faces is None:
                raise UnloaderError("this arm geometry has neither coal BVHs nor the faces to build them")
            self.medial_bvh = bvh(self.femur_vertices, faces[medial])
            self.lateral_bvh = bvh(self.femur_vertices, faces[~medial])
            self.tibia_bvh = bvh(self.tibia_vertices, self.tibia_faces)
        return self

    def adjacency(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The femur mesh's vertex adjacency as CSR arrays (indptr, neighbours), None without faces."""
        if self._adjacency is None and self.femur_faces is not None:
            self._adjacency = vertex_adjacency(np.asarray(self.femur_faces), len(self.femur_vertices))
        return self._adjacency


def _homogeneous(rotation, translation) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, translation
    return T


def _transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def arm_geometry_from_meshes(
    femur: trimesh.Trimesh,
    tibia: trimesh.Trimesh,
    *,
    knee_in_tibia=None,
    femur_in_knee=None,
    lateral_sign: float = 1.0,
    femur_joint: int | None = None,
    tibia_joint: int | None = None,
) -> ArmGeometry:
    """:class:`ArmGeometry` from a femur surface (femur frame) and a tibia surface (tibia frame), m.

    ``knee_in_tibia`` (4, 4): knee frame in the tibia frame (identity by default).
    ``femur_in_knee`` (4, 4): femur frame in the knee frame at the pose used to split the
    condyles (identity by default); vertices with ξ·lateral_sign < 0 there are medial. The
    femur's vertex normals must point out of the bone (toward the tibia), the tibia's up.

    Example
    -------
    >>> import trimesh
    >>> fem = trimesh.creation.icosphere(3, radius=0.02).apply_translation((0.0, 0.023, 0.005))
    >>> geo = arm_geometry_from_meshes(fem, trimesh.creation.box((0.06, 0.002, 0.08)).subdivide().subdivide())
    >>> bool(0.3 < geo.femur_medial.mean() < 0.5)  # the sphere's part at ξ < 0 is "medial"
    True
    """
    knee_in_tibia = np.eye(4) if knee_in_tibia is None else np.asarray(knee_in_tibia, dtype=float)
    femur_in_knee = np.eye(4) if femur_in_knee is None else np.asarray(femur_in_knee, dtype=float)
    fv, ff = np.asarray(femur.vertices, dtype=float), np.asarray(femur.faces)
    xi = _transform(femur_in_knee, fv)[:, 2] * lateral_sign
    medial_faces = _transform(femur_in_knee, fv[ff].mean(axis=1))[:, 2] * lateral_sign < 0
    if medial_faces.all() or not medial_faces.any():
        raise UnloaderError("the femur surface does not straddle the knee reference point (no two condyles)")
    tv, tf = np.asarray(tibia.vertices, dtype=float), np.asarray(tibia.faces)
    areas = np.zeros(len(tv))
    np.add.at(areas, tf.ravel(), np.repeat(tibia.area_faces / 3.0, 3))  # vertex share of its triangles
    return ArmGeometry(
        femur_vertices=fv,
        femur_normals=np.asarray(femur.vertex_normals, dtype=float),
        femur_medial=xi < 0,
        tibia_vertices=tv,
        tibia_areas=areas,
        knee_in_tibia=knee_in_tibia,
        lateral_sign=float(lateral_sign),
        edge_m=2.0 * float(femur.edges_unique_length.mean()),
        femur_joint=femur_joint,
        tibia_joint=tibia_joint,
        femur_faces=ff,
        femur_medial_faces=medial_faces,
        tibia_faces=tf,
    )


def _scratch_data(kmodel):
    """A ``pin.Data`` of ``kmodel.model`` reused by this thread's calls (:func:`pipeline.control.plant.scratch_data`):
    a full-body model's takes 5-35 ms to create, twice a trial. Each use starts with
    ``forwardKinematics``, which sets the joint placements read after it."""
    from pipeline.control.plant import scratch_data

    return scratch_data(kmodel)


def _knee_placements(kmodel, femur_joint: int, tibia_joint: int) -> tuple[np.ndarray, np.ndarray]:
    """(knee frame in the tibia joint's frame, femur joint's frame in the knee frame), 4×4, at the
    model's default pose: where the knee surfaces sit relative to the knee frame."""
    import pinocchio as pin

    frame = kmodel.model.frames[kmodel.knee_frame_id]
    if frame.parentJoint != tibia_joint:
        raise UnloaderError(f"model {kmodel.name!r}: the tibia surface is not on the knee frame's joint")
    data = _scratch_data(kmodel)
    pin.forwardKinematics(kmodel.model, data, kmodel.default_configuration())
    knee_in_tibia = _homogeneous(frame.placement.rotation, frame.placement.translation)
    relative = data.oMi[tibia_joint].inverse() * data.oMi[femur_joint]
    return knee_in_tibia, np.linalg.inv(knee_in_tibia) @ _homogeneous(relative.rotation, relative.translation)


def _joint_mesh(kmodel, label: str) -> tuple[trimesh.Trimesh, int]:
    """A collision mesh of the model in its parent joint's frame (m), and that joint."""
    import trimesh

    from pipeline.model.meshes import _collision_mesh, _mesh_arrays

    vertices, faces, joint = _mesh_arrays(_collision_mesh(kmodel, label))
    return trimesh.Trimesh(vertices, faces, process=False), int(joint)


def arm_geometry(kmodel) -> ArmGeometry:
    """:class:`ArmGeometry` of a model loaded with ``geometry=True`` (femur/tibia subchondral surfaces).

    The condyles are split at the model's default pose (as ``condyle_geometry`` does).
    """
    if kmodel.collision_model is None:
        raise UnloaderError(f"model {kmodel.name!r} was loaded without geometry: load_model(..., geometry=True)")
    femur, femur_joint = _joint_mesh(kmodel, "femur_subchondral")
    tibia, tibia_joint = _joint_mesh(kmodel, "tibia_subchondral")
    knee_in_tibia, femur_in_knee = _knee_placements(kmodel, femur_joint, tibia_joint)
    return arm_geometry_from_meshes(femur, tibia, knee_in_tibia=knee_in_tibia, femur_in_knee=femur_in_knee,
                                    lateral_sign=kmodel.knee.lateral_sign, femur_joint=femur_joint,
                                    tibia_joint=tibia_joint)


_GEOMETRY_CACHE: dict = {}  # per process: key of the URDF, its meshes and the knee → ArmGeometry
_GEOMETRY_CACHE_SIZE = 16


def _urdf_knee_meshes(kmodel) -> dict | None:
    """The braced knee's femur/tibia subchondral collision meshes as the model's URDF declares
    them: label → (mesh file, scale (3,), pose in the parent joint's frame (4, 4), joint id).
    None when the URDF declares either without the file existing or not at all."""
    import pinocchio as pin

    from pipeline.model.loader import _mesh_path

    urdf = getattr(kmodel, "urdf_path", None)
    knee = getattr(kmodel, "knee", None)
    if urdf is None or knee is None:
        return None
    urdf = Path(urdf)
    bodies = kmodel.sidecar.get("bodies", {})
    body_of = {"femur": knee.femur_body, "tibia": knee.tibia_body}
    links = {role: bodies.get(body, {}).get("link") for role, body in body_of.items()}
    found = {}
    for label, role, filename, xyz, rpy, scale in _urdf_collisions(urdf, tuple(sorted(links.items(), key=str))):
        path = _mesh_path(filename, urdf, [urdf.parent.parent, urdf.parent])
        if path is None or not path.is_file():
            return None
        frame = kmodel.model.frames[kmodel.body_frame(body_of[role])]
        in_joint = frame.placement * pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
        found[label] = (path, np.broadcast_to(scale, (3,)).astype(float),
                        _homogeneous(in_joint.rotation, in_joint.translation), int(frame.parentJoint))
    return found if len(found) == 2 else None


_COLLISIONS_CACHE: dict = {}  # per process: (URDF path, size, mtime, links) → its knee collision meshes


def _urdf_collisions(urdf: Path, links: tuple) -> list[tuple]:
    """The femur/tibia subchondral collision meshes the URDF declares on the links
    ``links`` ((role, link name), ...): (label, role, file name, xyz, rpy, scale) each, the first
    of each label. Parsed once per process and URDF version (path, size, modification time)."""
    import xml.etree.ElementTree as ET

    status = urdf.stat()
    key = (str(urdf.resolve()), status.st_size, status.st_mtime_ns, links)
    if key in _COLLISIONS_CACHE:
        return _COLLISIONS_CACHE[key]
    roles = dict(links)
    found = {}
    for link in ET.parse(urdf).getroot().iter("link"):
        role = next((r for r, name in roles.items() if name == link.get("name")), None)
        if role is None:
            continue
        label = f"{role}_subchondral"
        for collision in link.iter("collision"):
            mesh = collision.find("geometry/mesh")
            if mesh is None or label not in Path(mesh.get("filename", "")).name or label in found:
                continue
            origin = collision.find("origin")
            xyz = np.fromstring(origin.get("xyz", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            rpy = np.fromstring(origin.get("rpy", "0 0 0"), sep=" ") if origin is not None else np.zeros(3)
            found[label] = (label, role, mesh.get("filename", ""), xyz, rpy, np.fromstring(mesh.get("scale", "1 1 1"), sep=" "))
    if len(_COLLISIONS_CACHE) >= _GEOMETRY_CACHE_SIZE:
        _COLLISIONS_CACHE.pop(next(iter(_COLLISIONS_CACHE)))
    _COLLISIONS_CACHE[key] = list(found.values())
    return _COLLISIONS_CACHE[key]


def _placed_mesh(path: Path, scale: np.ndarray, pose: np.ndarray) -> trimesh.Trimesh:
    """A mesh file scaled and placed in its joint's frame (m), as :func:`_joint_mesh` reads it."""
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    return trimesh.Trimesh(_transform(pose, np.asarray(mesh.vertices) * scale), np.asarray(mesh.faces), process=False)


def knee_arm_geometry(kmodel) -> ArmGeometry | None:
    """:class:`ArmGeometry` of the braced knee straight from the model's URDF collision meshes
    (no Pinocchio GeometryModel needed), or None when the model declares no knee meshes.

    The same geometry as :func:`arm_geometry` on the model loaded with ``geometry=True``
    (tests/contact/test_contact_arms.py), cached per process by the URDF, the mesh files
    (path, size, modification time), their placement and the knee frame: a batch worker
    running many trials of one model reads and prepares the meshes once. Its arrays (and the
    femur's vertex adjacency) are also kept on disk (:func:`arm_cache_dir`), keyed by the mesh
    files' bytes, the exact placements and this module's code: a new worker loads them in a few
    milliseconds instead of reading and preparing the meshes (~0.1 s per model, and trimesh's import).
    """
    meshes = _urdf_knee_meshes(kmodel)
    if meshes is None:
        return None
    femur_file, femur_scale, femur_pose, femur_joint = meshes["femur_subchondral"]
    tibia_file, tibia_scale, tibia_pose, tibia_joint = meshes["tibia_subchondral"]
    knee_in_tibia, femur_in_knee = _knee_placements(kmodel, femur_joint, tibia_joint)
    stats = [(str(f.resolve()), f.stat().st_size, f.stat().st_mtime_ns) for f in (femur_file, tibia_file)]
    key = (tuple(stats), femur_scale.tobytes(), femur_pose.tobytes(), tibia_scale.tobytes(), tibia_pose.tobytes(),
           femur_in_knee.round(12).tobytes(), knee_in_tibia.round(12).tobytes(), float(kmodel.knee.lateral_sign),
           femur_joint, tibia_joint)
    geometry = _GEOMETRY_CACHE.get(key)
    if geometry is None:
        disk_key = _disk_key((femur_file, tibia_file), (femur_scale, femur_pose, tibia_scale, tibia_pose, femur_in_knee,
                                                        knee_in_tibia), (float(kmodel.knee.lateral_sign), femur_joint, tibia_joint))
        geometry = _read_geometry(disk_key, float(kmodel.knee.lateral_sign), femur_joint, tibia_joint)
        if geometry is None:
            geometry = arm_geometry_from_meshes(
                _placed_mesh(femur_file, femur_scale, femur_pose), _placed_mesh(tibia_file, tibia_scale, tibia_pose),
                knee_in_tibia=knee_in_tibia, femur_in_knee=femur_in_knee, lateral_sign=kmodel.knee.lateral_sign,
                femur_joint=femur_joint, tibia_joint=tibia_joint)
            _store_geometry(disk_key, geometry)
        if len(_GEOMETRY_CACHE) >= _GEOMETRY_CACHE_SIZE:
            _GEOMETRY_CACHE.pop(next(iter(_GEOMETRY_CACHE)))
        _GEOMETRY_CACHE[key] = geometry
    return geometry


_STORED = ("femur_vertices", "femur_normals", "femur_medial", "tibia_vertices", "tibia_areas", "knee_in_tibia",
           "femur_faces", "femur_medial_faces", "tibia_faces", "edge_m", "indptr", "neighbours")


def arm_cache_dir() -> Path:
    """Where prepared knee-arm geometries are kept between runs: ``$UNLOADER_CACHE_DIR/arm-geometry``,
    else ``$XDG_CACHE_HOME/unloader/arm-geometry``, else ``~/.cache/unloader/arm-geometry``."""
    import os

    if os.environ.get("UNLOADER_CACHE_DIR"):
        return Path(os.environ["UNLOADER_CACHE_DIR"]) / "arm-geometry"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "unloader" / "arm-geometry"


_CODE_DIGEST: list = []


def _disk_key(files, arrays, scalars) -> str:
    """SHA-256 of the mesh files' bytes, the placement arrays' exact bytes, the scalars, this
    module's source and the trimesh and numpy versions (what the prepared geometry depends on)."""
    import hashlib

    if not _CODE_DIGEST:
        from importlib.metadata import PackageNotFoundError, version

        h = hashlib.sha256(Path(__file__).read_bytes())
        for package in ("trimesh", "numpy"):
            try:
                h.update(f"{package}={version(package)}".encode())
            except PackageNotFoundError:
                h.update(f"{package}=none".encode())
        _CODE_DIGEST.append(h.hexdigest())
    h = hashlib.sha256(_CODE_DIGEST[0].encode())
    for file in files:
        h.update(Path(file).read_bytes())
    for array in arrays:
        a = np.ascontiguousarray(array, dtype=float)
        h.update(repr(a.shape).encode() + a.tobytes())
    h.update(repr(scalars).encode())
    return h.hexdigest()[:32]


def _read_geometry(key: str, lateral_sign: float, femur_joint: int, tibia_joint: int) -> ArmGeometry | None:
    """The stored geometry of ``key``, None when absent or unreadable (it is then prepared again)."""
    path = arm_cache_dir() / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as stored:
            a = {name: stored[name] for name in _STORED}
    except FileNotFoundError:
        return None
    except Exception as error:  # noqa: BLE001 - a damaged entry is only a cache miss
        log.debug("arm geometry cache entry %s unreadable (%s); prepared again", path, error)
        return None
    n_femur, n_tibia = len(a["femur_vertices"]), len(a["tibia_vertices"])
    faces_ok = all(f.ndim == 2 and f.shape[1:] == (3,) and (not f.size or (f.min() >= 0 and f.max() < n))
                   for f, n in ((a["femur_faces"], n_femur), (a["tibia_faces"], n_tibia)))
    if not (faces_ok and a["femur_vertices"].shape == a["femur_normals"].shape == (n_femur, 3)
            and a["femur_medial"].shape == (n_femur,) and a["tibia_vertices"].shape == (n_tibia, 3)
            and a["tibia_areas"].shape == (n_tibia,) and a["knee_in_tibia"].shape == (4, 4)
            and a["femur_medial_faces"].shape == (len(a["femur_faces"]),) and a["indptr"].shape == (n_femur + 1,)
            and a["neighbours"].shape == (int(a["indptr"][-1]),)
            and (not a["neighbours"].size or 0 <= a["neighbours"].min() <= a["neighbours"].max() < n_femur)):
        return None
    return ArmGeometry(
        femur_vertices=a["femur_vertices"], femur_normals=a["femur_normals"], femur_medial=a["femur_medial"],
        tibia_vertices=a["tibia_vertices"], tibia_areas=a["tibia_areas"], knee_in_tibia=a["knee_in_tibia"],
        lateral_sign=lateral_sign, edge_m=float(a["edge_m"]), femur_joint=femur_joint, tibia_joint=tibia_joint,
        femur_faces=a["femur_faces"], femur_medial_faces=a["femur_medial_faces"], tibia_faces=a["tibia_faces"],
        _adjacency=(a["indptr"], a["neighbours"]),
    )


def _store_geometry(key: str, geometry: ArmGeometry) -> None:
    """Keep ``geometry``'s arrays under ``key``: written to a temporary file and renamed (readers never
    see half a file); a cache that cannot be written is skipped."""
    import os
    import tempfile

    indptr, neighbours = geometry.adjacency()
    arrays = {name: getattr(geometry, name) for name in _STORED[:-3]}
    arrays.update(edge_m=np.float64(geometry.edge_m), indptr=indptr, neighbours=neighbours)
    folder = arm_cache_dir()
    temporary = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(prefix=f".{key}-", suffix=".npz", dir=folder)
        with os.fdopen(handle, "wb") as file:
            np.savez(file, **{name: np.asarray(value) for name, value in arrays.items()})
        os.replace(temporary, folder / f"{key}.npz")
    except OSError as error:
        log.debug("arm geometry cache not written (%s)", error)
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)


def femur_in_tibia(kmodel, q_frames, geometry: ArmGeometry) -> np.ndarray:
    """(N, 4, 4) pose of the femur joint frame in the tibia joint frame for each configuration."""
    import pinocchio as pin

    q = np.atleast_2d(np.asarray(q_frames, dtype=float))
    if q.shape[1] != kmodel.model.nq:
        raise UnloaderError(f"q_frames must be (N, {kmodel.model.nq}) Pinocchio configurations, got {q.shape}")
    data = _scratch_data(kmodel)
    out = np.empty((len(q), 4, 4))
    for k, qk in enumerate(q):
        pin.forwardKinematics(kmodel.model, data, qk)
        rel = data.oMi[geometry.tibia_joint].inverse() * data.oMi[geometry.femur_joint]
        out[k] = _homogeneous(rel.rotation, rel.translation)
    return out


# --------------------------------------------------------------------------- contact points


EXACT_ROWS_MAX = 4  # frames on which the nearest femur vertices are found exactly (k-d tree), spread evenly
EXACT_EVERY = 128  # frames: at least one exact frame per 128 (up to EXACT_ROWS_MAX)
SKIP_MARGIN_M = 0.5e-3  # m: a plateau vertex is skipped while its gap bound clears the patch level by this much
_GAP_KERNEL = None


def vertex_adjacency(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """A triangle mesh's vertex adjacency as CSR arrays: the neighbours of vertex i are
    ``neighbours[indptr[i]:indptr[i + 1]]``."""
    faces = np.asarray(faces, dtype=np.int64)
    a = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], faces[:, 1], faces[:, 2], faces[:, 0]])
    b = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], faces[:, 0], faces[:, 1], faces[:, 2]])
    codes = np.unique(a * n_vertices + b)  # each directed edge once, sorted by its first vertex
    indptr = np.searchsorted(codes // n_vertices, np.arange(n_vertices + 1))
    return indptr.astype(np.int64), np.ascontiguousarray(codes % n_vertices, dtype=np.int64)


def _gap_loop(vertices, normals, femur_medial, indptr, neighbours, tibia, areas, rotation, translation, travel, exact_rows,
              exact_row, edge, band, margin, keep_gap, keep_nearest, centre, g_min, area):
    """Frames t in order; per plateau vertex k, placed in the femur frame (p = Rᵀ (p_tibia − t)):
    on a frame with ``exact_row[t] = r ≥ 0`` its nearest femur vertex is ``exact_rows[r, k]``;
    on the others, start at its nearest vertex of frame t − 1 and move to the closest neighbour
    while that is closer; then the gap of :func:`gap_field`, and the frame's patches of
    :func:`patch_centroids` (``centre``, ``g_min``, ``area``, the same sums in the same order).

    Only the frame before and the current frame are held (rows of n_tibia); ``keep_gap`` and
    ``keep_nearest`` (N, n_tibia), when not empty, receive every frame's gaps and nearest vertices.

    Far vertices are skipped (see :func:`gap_field`). ``travel[t]`` (m) bounds how far any plateau
    vertex has moved relative to the femur from frame 0 to t along the way, so a vertex last
    computed on frame r with gap g_r has, on frame t, a gap of at least
    ``g_r − (travel[t] − travel[r])`` (the gap changes no faster than the point moves). While that
    bound exceeds the patch level (``g_min + band`` of either condyle, of the frame before, plus
    ``margin``) the vertex can be in neither patch nor hold a condyle's smallest gap: the bound is
    stored instead. When the frame's own level turns out above a stored bound, that vertex is
    computed after all (a second pass), so a stored bound always exceeds the frame's level."""
    n_tibia = tibia.shape[0]
    keep = keep_gap.shape[0] > 0
    reach = np.zeros(n_tibia)  # g_r + travel[r] of the vertex's last computed frame r
    skipped = np.zeros(n_tibia, dtype=np.bool_)
    gap = np.empty(n_tibia)  # this frame's gaps (or stored bounds)
    previous = np.zeros(n_tibia, dtype=np.int64)  # the nearest femur vertices of the frame before
    nearest = np.zeros(n_tibia, dtype=np.int64)  # and of this frame
    medial = np.zeros(n_tibia, dtype=np.bool_)
    level = math.inf
    for t in range(rotation.shape[0]):
        R = rotation[t]
        descend = exact_row[t] < 0
        if not descend:
            nearest[:] = exact_rows[exact_row[t]]
        threshold = level + margin + travel[t]
        low_medial, low_lateral, low_skipped = math.inf, math.inf, math.inf
        for second in range(2):
            for k in range(n_tibia):
                if second:
                    if not skipped[k] or gap[k] > level:
                        continue
                    current = nearest[k]
                else:
                    current = previous[k] if descend else nearest[k]
                    if descend and reach[k] > threshold:
                        bound = reach[k] - travel[t]
                        gap[k], nearest[k], skipped[k] = bound, current, True
                        low_skipped = min(low_skipped, bound)
                        continue
                skipped[k] = False
                ax, ay, az = tibia[k, 0] - translation[t, 0], tibia[k, 1] - translation[t, 1], tibia[k, 2] - translation[t, 2]
                x = R[0, 0] * ax + R[1, 0] * ay + R[2, 0] * az
                y = R[0, 1] * ax + R[1, 1] * ay + R[2, 1] * az
                z = R[0, 2] * ax + R[1, 2] * ay + R[2, 2] * az
                dx, dy, dz = x - vertices[current, 0], y - vertices[current, 1], z - vertices[current, 2]
                best = dx * dx + dy * dy + dz * dz
                if descend:
                    while True:
                        step = -1
                        for e in range(indptr[current], indptr[current + 1]):
                            j = neighbours[e]
                            ex, ey, ez = x - vertices[j, 0], y - vertices[j, 1], z - vertices[j, 2]
                            d = ex * ex + ey * ey + ez * ez
                            if d < best:
                                best, step = d, j
                        if step < 0:
                            break
                        current = step
                    nearest[k] = current
                    dx, dy, dz = x - vertices[current, 0], y - vertices[current, 1], z - vertices[current, 2]
                normal = dx * normals[current, 0] + dy * normals[current, 1] + dz * normals[current, 2]
                if best - normal * normal > edge * edge:  # off the femur surface's edge: Euclidean
                    distance = math.sqrt(best)
                    g = distance if normal > 0 else (-distance if normal < 0 else 0.0)
                else:
                    g = normal
                gap[k], reach[k] = g, g + travel[t]
                if femur_medial[current]:
                    low_medial = min(low_medial, g)
                else:
                    low_lateral = min(low_lateral, g)
            level = max(low_medial, low_lateral) + band
            if low_skipped > level:  # every stored bound clears the frame's level
                break
        for k in range(n_tibia):
            medial[k] = femur_medial[nearest[k]]
        _frame_patches(gap, medial, areas, tibia, band, centre[t], g_min[t], area[t])
        if keep:
            keep_gap[t] = gap
            keep_nearest[t] = nearest
        previous, nearest = nearest, previous


def plateau_travel(tibia: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(N,) m: a bound on how far any plateau vertex has moved in the femur frame from frame 0 to
    each frame, summed frame to frame. p = Rᵀ (p_tibia − t) = Rᵀ (p_tibia − c) + Rᵀ (c − t), so from
    one frame to the next p moves by at most ‖ΔR‖_F·max|p_tibia − c| plus the motion of the
    plateau's centre c (enlarged by 1e-9 relative and 1e-15 m against round-off)."""
    if len(rotation) < 2:
        return np.zeros(len(rotation))
    centre = tibia.mean(axis=0)
    radius = float(np.max(np.linalg.norm(tibia - centre, axis=1)))
    centre_path = np.einsum("nji,nj->ni", rotation, centre[None] - translation)  # Rᵀ (c − t)
    step = (np.linalg.norm(np.diff(rotation, axis=0), axis=(1, 2)) * radius
            + np.linalg.norm(np.diff(centre_path, axis=0), axis=1))
    return np.concatenate([[0.0], np.cumsum(step * (1.0 + 1e-9) + 1e-15)])


def _gap_kernel():
    global _GAP_KERNEL
    if _GAP_KERNEL is None:
        _GAP_KERNEL = _compiled(_gap_loop)
    return _GAP_KERNEL


def _compiled(loop):
    """``loop`` compiled (numba), after the per-frame patch sums it calls (compiled once, rebound here)."""
    import numba

    global _frame_patches
    if not hasattr(_frame_patches, "py_func"):
        _frame_patches = numba.njit(cache=True, nogil=True)(_frame_patches)
    return numba.njit(cache=True, nogil=True)(loop)


def exact_rows(n_frames: int) -> np.ndarray:
    """The frames on which :func:`gap_field`'s descent is reset to the exact nearest vertices."""
    count = min(EXACT_ROWS_MAX, max(1, -(-n_frames // EXACT_EVERY)))
    return np.unique(np.linspace(0, n_frames - 1, count).round().astype(int)) if n_frames else np.zeros(0, int)


def _descent(geometry: ArmGeometry, poses: np.ndarray, band_m: float, gap=None, nearest=None) -> dict:
    """The compiled descent of :func:`gap_field` over ``poses`` (N, 4, 4), with each frame's
    patches of :func:`patch_centroids` found as it goes (the same sums): {'medial', 'lateral'}:
    (centre (N, 3), g_min (N,), area (N,)). ``gap``, ``nearest`` (N, n_tibia), if given, receive
    every frame's gaps and nearest femur vertices; otherwise only two frames are held at a time."""
    R, t = np.ascontiguousarray(poses[:, :3, :3]), np.ascontiguousarray(poses[:, :3, 3])
    n, tibia = len(poses), np.ascontiguousarray(geometry.tibia_vertices)
    indptr, neighbours = geometry.adjacency()
    rows = exact_rows(n)
    p = np.matmul(tibia[None] - t[rows, None, :], R[rows])  # p_femur = Rᵀ (p_tibia − t)
    exact = geometry.femur_tree.query(p.reshape(-1, 3))[1].reshape(len(rows), -1)  # one thread: a batch runs a trial per core
    exact_row = np.full(n, -1, dtype=np.int64)
    exact_row[rows] = np.arange(len(rows))
    empty = np.empty((0, 0))
    centre, g_min, area = np.empty((n, 2, 3)), np.empty((n, 2)), np.empty((n, 2))
    _gap_kernel()(np.ascontiguousarray(geometry.femur_vertices), np.ascontiguousarray(geometry.femur_normals),
                  np.ascontiguousarray(geometry.femur_medial), indptr, neighbours, tibia,
                  np.ascontiguousarray(geometry.tibia_areas), R, t, plateau_travel(tibia, R, t),
                  np.ascontiguousarray(exact, dtype=np.int64), exact_row, float(geometry.edge_m), float(band_m),
                  SKIP_MARGIN_M, empty if gap is None else gap, empty.astype(np.int64) if nearest is None else nearest,
                  centre, g_min, area)
    return {side: (centre[:, c], g_min[:, c], area[:, c]) for c, side in enumerate(("medial", "lateral"))}


def gap_field(geometry: ArmGeometry, poses: np.ndarray, *, exact: bool = False, band_m: float = DEFAULT_BAND_M) -> tuple[np.ndarray, np.ndarray]:
    """Gap (N, n_tibia) m of every plateau vertex to the femur, and its condyle (True = medial).

    ``g = (p − v)·n``: p the plateau vertex in the femur frame, v the nearest femur vertex, n
    its outward normal; negative where the surfaces intersect. Where p is off the femur surface's
    edge (its offset from v along the tangent plane exceeds ``geometry.edge_m``, twice the mean
    femur edge length) the signed Euclidean distance ``sign(g)·|p − v|`` is used instead.
    ``poses`` (N, 4, 4): femur in tibia, consecutive frames of a trial.

    Nearest vertices: exactly (``scipy.spatial.cKDTree``) on a few frames spread over the trial
    (:func:`exact_rows`), and on the others (compiled, numba) by a descent on the femur mesh from
    each point's nearest vertex of the frame before: move to the closest neighbouring vertex
    while it is closer. Seen from a few millimetres a smooth surface has one such minimum; where
    the descent stops in another, that vertex is within 0.5 % as close (measured on every shipped
    trial: 0.01 % of the points; arms within 0.002 mm of the exact query, 10-50× faster;
    tests/contact/test_contact_arms.py). ``exact=True``, or without numba or the femur's faces:
    the k-d tree on every frame.

    On the descent path a plateau vertex far from both patches is not recomputed on every frame:
    its gap is bounded below by its gap when last computed less how far it has moved since
    (relative to the femur), and while that bound is above the patch level (``g_min + band_m`` of
    the frame before, plus SKIP_MARGIN_M; and above the frame's own level, checked after) the
    bound is stored in ``gap`` instead: such a vertex is in neither patch and holds no condyle's
    smallest gap, so :func:`patch_centroids` gives the same result (tests/contact/test_fast_arms.py).
    On the shipped trials a third to a half of the plateau vertices are skipped on a frame.
    """
    from pipeline.control.compiled import available

    if not exact and available() and geometry.adjacency() is not None:
        n, n_tibia = len(poses), len(geometry.tibia_vertices)
        gap, nearest = np.empty((n, n_tibia)), np.empty((n, n_tibia), dtype=np.int64)
        _descent(geometry, poses, band_m, gap, nearest)
        return gap, geometry.femur_medial[nearest]
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    p = np.matmul(geometry.tibia_vertices[None] - t[:, None, :], R)  # p_femur = Rᵀ (p_tibia − t), all frames
    dist, idx = geometry.femur_tree.query(p.reshape(-1, 3), workers=-1)
    idx, dist = idx.reshape(p.shape[:2]), dist.reshape(p.shape[:2])
    normal_part = np.einsum("nkj,nkj->nk", p - geometry.femur_vertices[idx], geometry.femur_normals[idx])
    tangential = np.sqrt(np.clip(dist**2 - normal_part**2, 0.0, None))
    # beyond the femur surface's edge the tangent plane would understate the gap: Euclidean there
    off_edge = tangential > geometry.edge_m
    gap = np.where(off_edge, np.sign(normal_part) * dist, normal_part)
    return gap, geometry.femur_medial[idx]


def _frame_patches(gap, medial, areas, vertices, band, centre, g_min, area):
    """One frame of :func:`_patch_loop`: ``gap``, ``medial`` (n_tibia,) in; ``centre`` (2, 3),
    ``g_min`` (2,), ``area`` (2,) out (NaN for a condyle no plateau vertex faces)."""
    low0, low1 = math.inf, math.inf
    for k in range(gap.shape[0]):
        if medial[k]:
            low0 = min(low0, gap[k])
        else:
            low1 = min(low1, gap[k])
    g_min[0], g_min[1] = low0, low1
    for c in range(2):
        sx = sy = sz = 0.0
        total = patch = 0.0
        level = g_min[c] + band
        if level == math.inf:  # no vertex faces this condyle (the caller's error)
            centre[c, 0], centre[c, 1], centre[c, 2], area[c] = math.nan, math.nan, math.nan, math.nan
            continue
        for k in range(gap.shape[0]):
            if medial[k] == (c == 0) and gap[k] < level:
                w = (level - gap[k]) * areas[k]
                sx += w * vertices[k, 0]
                sy += w * vertices[k, 1]
                sz += w * vertices[k, 2]
                total += w
                patch += areas[k]
        centre[c, 0], centre[c, 1], centre[c, 2] = sx / total, sy / total, sz / total
        area[c] = patch


def _patch_loop(gap, medial, areas, vertices, band, centre, g_min, area):
    """Per frame and condyle (0 medial, 1 lateral): the smallest gap, the weighted centroid and the
    patch area of :func:`patch_centroids`."""
    for t in range(gap.shape[0]):
        _frame_patches(gap[t], medial[t], areas, vertices, band, centre[t], g_min[t], area[t])


_PATCH_KERNEL = None


def patch_centroids(geometry: ArmGeometry, gap: np.ndarray, medial: np.ndarray, band_m: float):
    """Per condyle: elastic-foundation centre of pressure (N, 3) in the tibia joint frame (m),
    the smallest gap g_min (N,) m and the patch area (N,) m² (plateau area with g < g_min + band).

    Weights ``max(0, g_min + band − g)·A`` (A: the plateau vertex's area share). Compiled (numba)
    when available; the numpy expression otherwise (the same sums, tests compare both).
    """
    from pipeline.control.compiled import available

    sides = (("medial", medial), ("lateral", ~medial))
    for side, mask in sides:
        if not np.all(mask.any(axis=1)):
            raise UnloaderError(f"no tibial-plateau vertex faces the {side} condyle")
    if available():
        global _PATCH_KERNEL
        if _PATCH_KERNEL is None:
            _PATCH_KERNEL = _compiled(_patch_loop)
        n = len(gap)
        centre, g_min, area = np.empty((n, 2, 3)), np.empty((n, 2)), np.empty((n, 2))
        _PATCH_KERNEL(np.ascontiguousarray(gap), np.ascontiguousarray(medial), np.ascontiguousarray(geometry.tibia_areas),
                      np.ascontiguousarray(geometry.tibia_vertices), float(band_m), centre, g_min, area)
        return {side: (centre[:, c], g_min[:, c], area[:, c]) for c, (side, _) in enumerate(sides)}
    out = {}
    for side, mask in sides:
        g = np.where(mask, gap, np.inf)
        g_min = g.min(axis=1)
        w = np.clip(g_min[:, None] + band_m - g, 0.0, None) * geometry.tibia_areas[None]
        area = np.where(g < g_min[:, None] + band_m, geometry.tibia_areas[None], 0.0).sum(axis=1)
        out[side] = (w @ geometry.tibia_vertices / w.sum(axis=1, keepdims=True), g_min, area)
    return out


def _patches(geometry: ArmGeometry, poses: np.ndarray, exact: bool, band_m: float) -> dict:
    """:func:`patch_centroids` of :func:`gap_field`; on the compiled descent path found frame by
    frame as the gaps are (:func:`_descent`: no (N, n_tibia) arrays, the same values to the bit,
    tests/contact/test_fast_arms.py)."""
    from pipeline.control.compiled import available

    if exact or not available() or geometry.adjacency() is None:
        gap, medial = gap_field(geometry, poses, exact=exact, band_m=band_m)
        return patch_centroids(geometry, gap, medial, band_m)
    patches = _descent(geometry, poses, band_m)
    for side, (_, g_min, _) in patches.items():
        if np.isinf(g_min).any():
            raise UnloaderError(f"no tibial-plateau vertex faces the {side} condyle")
    return patches


def _coal_points(geometry: ArmGeometry, poses: np.ndarray):
    """coal per frame and condyle: distance (N, 2) m (0 if intersecting), closest/penetration-centre
    points on the tibia (N, 2, 3) in the tibia frame, and intersecting (N, 2) bool."""
    import coal

    geometry = geometry.with_bvhs()
    n = len(poses)
    distance, points, hit = np.zeros((n, 2)), np.zeros((n, 2, 3)), np.zeros((n, 2), dtype=bool)
    request, crequest = coal.DistanceRequest(), coal.CollisionRequest()
    crequest.num_max_contacts = 10000
    identity = coal.Transform3s()
    for k, T in enumerate(poses):
        tf = coal.Transform3s(T[:3, :3], T[:3, 3])
        for j, condyle in enumerate((geometry.medial_bvh, geometry.lateral_bvh)):
            result = coal.DistanceResult()
            d = coal.distance(condyle, tf, geometry.tibia_bvh, identity, request, result)
            distance[k, j], points[k, j] = max(d, 0.0), result.getNearestPoint2()
            if d <= 0.0:
                contacts = coal.CollisionResult()
                m = coal.collide(condyle, tf, geometry.tibia_bvh, identity, crequest, contacts)
                if m:
                    c = [contacts.getContact(i) for i in range(m)]
                    depth = np.array([abs(ci.penetration_depth) for ci in c]) + 1e-12
                    points[k, j] = depth @ np.array([ci.pos for ci in c]) / depth.sum()
                hit[k, j] = True
    return distance, points, hit


# --------------------------------------------------------------------------- arms


@dataclass
class ContactArms:
    """Per-frame mesh-based contact arms (SI).

    ``r_MA``, ``r_LA`` (N,) m: positive lever arms. ``medial_point``, ``lateral_point`` (N, 3) m:
    contact points in the tibia's knee frame (ζ, η, ξ about the reference point).
    ``method`` (N,) 'distance' (both condyles clear of the plateau) or 'penetration'.
    ``distance`` (N, 2) m: coal distance medial/lateral (0 when intersecting); ``gap_min``
    (N, 2) m: smallest gap of the gap field (negative = intersection depth); ``patch_area``
    (N, 2) m²: plateau area of each patch (``point = 'patch'``). ``time`` (N,) s or None.
    """

    r_MA: np.ndarray
    r_LA: np.ndarray
    medial_point: np.ndarray
    lateral_point: np.ndarray
    method: np.ndarray
    distance: np.ndarray
    gap_min: np.ndarray
    patch_area: np.ndarray | None = None
    time: np.ndarray | None = None
    point: str = "patch"
    band_m: float = DEFAULT_BAND_M
    model: str = ""

    @property
    def source(self) -> str:
        """The provenance line for ``ContactResult.sources['arms']``."""
        how = (f"elastic-foundation patch centroid, band {self.band_m * 1e3:g} mm" if self.point == "patch"
               else "closest points / penetration centroid")
        return f"{SOURCE}: {self.model} subchondral meshes, {how}, per frame"

    def summary(self, mask=None) -> dict:
        """Mean/min/max of the arms (m) over ``mask`` (all frames by default) and the method counts.

        Example
        -------
        >>> a = ContactArms(np.array([0.02, 0.022]), np.array([0.018, 0.02]), np.zeros((2, 3)), np.zeros((2, 3)),
        ...                 np.array(["distance", "distance"]), np.zeros((2, 2)), np.zeros((2, 2)))
        >>> s = a.summary(); round(s["r_MA_mean_m"], 4), s["frames_penetration"]
        (0.021, 0)
        """
        m = np.ones(len(self.r_MA), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        out = {}
        for name in ("r_MA", "r_LA"):
            v = getattr(self, name)[m]
            out.update({f"{name}_mean_m": float(v.mean()), f"{name}_min_m": float(v.min()),
                        f"{name}_max_m": float(v.max())})
        out["frames"] = int(m.sum())
        out["frames_penetration"] = int(np.sum(self.method[m] == "penetration"))
        return out

    def at(self, time) -> tuple[np.ndarray, np.ndarray]:
        """r_MA, r_LA (m) interpolated linearly onto ``time`` (s; held constant beyond the ends)."""
        if self.time is None:
            raise UnloaderError("these contact arms have no time stamps")
        t = np.asarray(time, dtype=float)
        return np.interp(t, self.time, self.r_MA), np.interp(t, self.time, self.r_LA)

    def contact_inputs(self, time, sources: dict | None = None) -> dict:
        """Keyword arguments of :func:`pipeline.contact.contact_stage` on ``time``: r_MA, r_LA, sources."""
        r_m, r_l = self.at(time)
        return {"r_MA": r_m, "r_LA": r_l, "sources": {**(sources or {}), "arms": self.source}}


def contact_arms_from_poses(
    geometry: ArmGeometry, poses, *, point: str = "patch", band_m: float = DEFAULT_BAND_M, time=None, model: str = "",
    coal: bool = True, exact: bool = False,
) -> ContactArms:
    """:class:`ContactArms` for femur poses in the tibia frame ``poses`` (N, 4, 4).

    ``coal=False`` (``point = 'patch'`` only): skip the coal queries, which the patch centroid does
    not use; ``distance`` is then NaN and ``method`` follows the gap field ('penetration' where a
    condyle's smallest gap is negative). ``exact``: the nearest femur vertices by the k-d tree on
    every frame (:func:`nearest_femur_vertices`).

    Example
    -------
    Two spherical condyles (R = 20 mm) centred at ξ = ∓20 mm, 2 mm above a flat plateau:

    >>> import trimesh
    >>> spheres = [trimesh.creation.icosphere(3, radius=0.02) for _ in range(2)]
    >>> for s, z in zip(spheres, (-0.02, 0.02)):
    ...     _ = s.apply_translation((0.0, 0.001 + 0.002 + 0.02, z))
    >>> plateau = trimesh.creation.box((0.06, 0.002, 0.08))
    >>> for _ in range(5):
    ...     plateau = plateau.subdivide()
    >>> geo = arm_geometry_from_meshes(trimesh.util.concatenate(spheres), plateau)
    >>> arms = contact_arms_from_poses(geo, np.eye(4)[None])
    >>> round(float(arms.r_MA[0]), 4), round(float(arms.r_LA[0]), 4), str(arms.method[0])
    (0.02, 0.02, 'distance')
    """
    if point not in ("patch", "closest"):
        raise UnloaderError(f"point must be 'patch' or 'closest', not {point!r}")
    if not band_m > 0:
        raise UnloaderError(f"band_m must be positive, not {band_m}")
    if not coal and point != "patch":
        raise UnloaderError("point = 'closest' needs the coal queries (coal=True)")
    poses = np.asarray(poses, dtype=float).reshape(-1, 4, 4)
    patches = _patches(geometry, poses, exact, band_m)
    if coal:
        distance, closest, hit = _coal_points(geometry, poses)
    else:
        distance = np.full((len(poses), 2), np.nan)
        hit = np.stack([patches["medial"][1], patches["lateral"][1]], axis=1) < 0.0
    if point == "patch":
        pts = np.stack([patches["medial"][0], patches["lateral"][0]], axis=1)
    else:
        pts = closest
    knee_inv = np.linalg.inv(geometry.knee_in_tibia)
    med, lat = _transform(knee_inv, pts[:, 0]), _transform(knee_inv, pts[:, 1])
    r_m, r_l = arms_from_contact_points(med, lat, np.zeros(3), [0.0, 0.0, geometry.lateral_sign])
    return ContactArms(
        r_MA=r_m,
        r_LA=r_l,
        medial_point=med,
        lateral_point=lat,
        method=np.where(hit.any(axis=1), "penetration", "distance"),
        distance=distance,
        gap_min=np.stack([patches["medial"][1], patches["lateral"][1]], axis=1),
        patch_area=np.stack([patches["medial"][2], patches["lateral"][2]], axis=1),
        time=None if time is None else np.asarray(time, dtype=float),
        point=point,
        band_m=band_m,
        model=model,
    )


def subsample(arms: ContactArms, keep: np.ndarray, n: int) -> ContactArms:
    """Arms computed on the frames ``keep`` (sorted indices, first and last included) spread to
    all ``n`` frames: points, distances, gaps and areas linearly in the frame index, the method
    of the nearest computed frame; the arms follow from the points (they are linear in them)."""
    k = np.arange(n)

    def lin(values):
        v = np.asarray(values, dtype=float)
        flat = v.reshape(len(keep), -1)
        return np.stack([np.interp(k, keep, col) for col in flat.T], axis=-1).reshape((n,) + v.shape[1:])

    nearest = keep[np.abs(k[:, None] - keep[None]).argmin(axis=1)]
    where = {j: i for i, j in enumerate(keep)}
    return ContactArms(
        r_MA=lin(arms.r_MA), r_LA=lin(arms.r_LA), medial_point=lin(arms.medial_point),
        lateral_point=lin(arms.lateral_point), method=arms.method[[where[j] for j in nearest]],
        distance=lin(arms.distance), gap_min=lin(arms.gap_min),
        patch_area=None if arms.patch_area is None else lin(arms.patch_area),
        time=None, point=arms.point, band_m=arms.band_m, model=arms.model,
    )


def mesh_contact_arms(
    kmodel, q_frames, *, time=None, point: str = "patch", band_m: float = DEFAULT_BAND_M,
    geometry: ArmGeometry | None = None, frame_step: int = 1, coal: bool = True, exact: bool = False,
) -> ContactArms:
    """Per-frame contact arms r_MA, r_LA (m) from the model's femur and tibia meshes.

    ``kmodel``: a :class:`~pipeline.model.loader.KneeBraceModel` loaded with ``geometry=True``;
    ``q_frames`` (N, nq) Pinocchio configurations (``kmodel.configuration(coords)[0]``);
    ``time`` (N,) s, optional (for :meth:`ContactArms.at`). ``point``: 'patch' (default) or
    'closest'; ``band_m``: approach of the patch (see the module docstring). ``frame_step`` k > 1:
    compute every k-th frame (and the last) and interpolate linearly in between (:func:`subsample`;
    on the shipped trials k = 2 halves the cost and changes the arms by up to 0.7 mm (subject01)
    and 2.1 mm (lenhart2015, where the lateral patch moves fast around toe-off), so k = 1 is the default).
    ``geometry``: by default :func:`knee_arm_geometry` (cached per process), else
    :func:`arm_geometry` of a model loaded with geometry. ``coal``, ``exact``: see
    :func:`contact_arms_from_poses`.

    Example
    -------
    >>> from pipeline.model import load_model
    >>> km = load_model("subject01")
    >>> arms = mesh_contact_arms(km, km.default_configuration()[None])
    >>> arms.medial_point.shape, bool(arms.medial_point[0, 2] < 0 < arms.lateral_point[0, 2])
    ((1, 3), True)
    """
    if int(frame_step) != frame_step or frame_step < 1:
        raise UnloaderError(f"frame_step must be a positive integer, not {frame_step}")
    geometry = geometry or knee_arm_geometry(kmodel) or arm_geometry(kmodel)
    poses = femur_in_tibia(kmodel, q_frames, geometry)
    keep = np.unique(np.r_[np.arange(0, len(poses), int(frame_step)), len(poses) - 1])
    arms = contact_arms_from_poses(geometry, poses[keep], point=point, band_m=band_m, model=kmodel.name, coal=coal,
                                   exact=exact)
    if len(keep) < len(poses):
        arms = subsample(arms, keep, len(poses))
    arms.time = None if time is None else np.asarray(time, dtype=float)
    return arms


def mesh_arms_for_dynamics(kmodel, dynamics, **kwargs) -> ContactArms:
    """:func:`mesh_contact_arms` on the dynamics stage's (filtered) coordinates and time.

    ``dynamics``: a :class:`~pipeline.dynamics.DynamicsResult` (``coordinate_names``, ``q``, ``time``).
    """
    coords = dict(zip(dynamics.coordinate_names, np.asarray(dynamics.q, dtype=float).T))
    q, _, _ = kmodel.configuration(coords)
    return mesh_contact_arms(kmodel, q, time=dynamics.time, **kwargs)


def has_knee_meshes(kmodel) -> bool:
    """True when the model was loaded with geometry and carries femur and tibia subchondral surfaces."""
    from pipeline.model.meshes import _collision_mesh

    try:
        _collision_mesh(kmodel, "femur_subchondral")
        _collision_mesh(kmodel, "tibia_subchondral")
    except UnloaderError:
        return False
    return True


def arms_for_run(kmodel, dynamics, loads, cfg) -> dict:
    """Keyword arguments of :func:`pipeline.contact.contact_stage` for ``cfg.arms`` (r_MA, r_LA, sources).

    ``'mesh'``: per-frame mesh arms (an error without knee meshes); ``'auto'``: mesh arms when the
    model's URDF declares knee meshes that exist, else the fixed split (the source line says
    which and why); ``'fixed'``: the fixed split. The meshes are read from the URDF once per
    process (:func:`knee_arm_geometry`); the coal queries, which the patch centroid does not
    use, run only for ``mesh_point = 'closest'``.
    """
    sources = dict(loads.sources)
    geometry = None
    if cfg.arms in ("auto", "mesh"):
        try:
            geometry = knee_arm_geometry(kmodel)
            if geometry is None and (cfg.arms == "mesh" or has_knee_meshes(kmodel)):
                geometry = arm_geometry(kmodel)  # an in-memory model's geometry, or the error saying what is missing
        except UnloaderError as error:
            if cfg.arms == "mesh":
                raise
            # the surfaces cannot be registered on this knee (e.g. its translations are coordinates held
            # at their defaults): the arms are a refinement, the fixed split still gives the loads
            log.warning("%s: knee surfaces not usable for contact arms (%s); using the fixed %g-mm split",
                        getattr(kmodel, "name", "model"), error.message, cfg.intercondylar_distance_m * 1e3)
            sources["arms"] = (f"fixed intercondylar split {cfg.intercondylar_distance_m * 1e3:g} mm "
                               f"(knee surfaces not usable: {error.message})")
            return {"sources": sources}
    if geometry is None:
        if cfg.arms == "auto":
            sources["arms"] = (f"fixed intercondylar split {cfg.intercondylar_distance_m * 1e3:g} mm "
                               f"(model {getattr(kmodel, 'name', '')!r} has no knee meshes)")
        return {"sources": sources}
    mesh = mesh_arms_for_dynamics(kmodel, dynamics, point=cfg.mesh_point, band_m=cfg.mesh_band_m, geometry=geometry,
                                  coal=cfg.mesh_point == "closest")
    inputs = mesh.contact_inputs(loads.time, sources)
    if cfg.arms == "auto":
        reason = implausible_mesh_arms(inputs["r_MA"], inputs["r_LA"], loaded_frames(loads.F_axial))
        if reason:  # the MR surfaces do not sit on this knee as they should (e.g. an implant, an odd frame)
            log.warning("%s: mesh contact arms %s; using the fixed %g-mm split (contact.arms = 'mesh' forces them)",
                        getattr(kmodel, "name", "model"), reason, cfg.intercondylar_distance_m * 1e3)
            sources["arms"] = (f"fixed intercondylar split {cfg.intercondylar_distance_m * 1e3:g} mm "
                               f"(mesh arms implausible: {reason})")
            return {"sources": sources}
    return inputs


ARM_RANGE_M = (0.012, 0.035)  # compartment arm, m: half of a 24–70 mm condyle-centre spacing
ARM_RATIO_MAX = 2.0  # lateral/medial arm ratio either way
LOADED_FRACTION = 0.5  # a frame is loaded when F_axial is at least this fraction of its peak
MAX_IMPLAUSIBLE_LOADED = 0.10  # share of loaded frames whose arms may be out of range


def loaded_frames(F_axial) -> np.ndarray:
    """Frames where the knee carries at least half of its peak compressive force (stance peaks):
    where the arms decide the compartment loads."""
    f = np.asarray(F_axial, dtype=float)
    peak = np.nanmax(f) if f.size else 0.0
    return f >= LOADED_FRACTION * peak if peak > 0 else np.ones(f.shape, dtype=bool)


def implausible_mesh_arms(r_MA, r_LA, loaded=None) -> str:
    """Why per-frame mesh arms cannot be a knee's (empty string when they can).

    The medial and lateral contact centres of natural and implanted knees sit roughly symmetric
    about the knee centre, 40–50 mm apart (Lerner et al. 2015; Kutzner's instrumented implants):
    a mean arm outside 12–35 mm or one arm more than twice the other means the MR-derived
    surfaces are not registered on this knee (an implant model, a knee frame far from the
    condyles), and the fixed split is the better estimate. The same holds frame by frame where
    the knee is loaded (``loaded``, a mask; default every frame): kinematics that move the tibia
    off the femur's condyles (a 6-DOF knee's plain IK, say) give arms of a few millimetres there,
    and with them a lift-off the knee does not have. More than 10 % of loaded frames out of
    range is implausible.

    Example
    -------
    >>> implausible_mesh_arms([0.020, 0.021], [0.022, 0.023])
    ''
    >>> implausible_mesh_arms([0.0096], [0.0361])
    'mean medial arm 9.6 mm, lateral 36.1 mm'
    >>> implausible_mesh_arms([0.020, -0.001], [0.022, 0.021])
    'no valid arm on 1 of 2 frames (a contact point at or across the knee centre)'
    >>> implausible_mesh_arms([0.020, 0.020, 0.005, 0.021], [0.022, 0.021, 0.013, 0.022])
    'medial 5.0-21.0 mm, lateral 13.0-22.0 mm on loaded frames: out of 12-35 mm or unbalanced on 25 % of them'
    """
    r_MA, r_LA = np.asarray(r_MA, dtype=float), np.asarray(r_LA, dtype=float)
    invalid = ~((r_MA > 0) & (r_LA > 0))  # NaN or a contact point across the knee centre: the split cannot use it
    if invalid.any():
        return f"no valid arm on {int(invalid.sum())} of {invalid.size} frames (a contact point at or across the knee centre)"
    m, l = float(np.nanmean(r_MA)), float(np.nanmean(r_LA))
    low, high = ARM_RANGE_M
    if not (low <= m <= high and low <= l <= high and max(m, l) <= ARM_RATIO_MAX * min(m, l)):
        return f"mean medial arm {m * 1e3:.1f} mm, lateral {l * 1e3:.1f} mm"
    mask = np.ones(r_MA.shape, dtype=bool) if loaded is None else np.broadcast_to(np.asarray(loaded, dtype=bool), r_MA.shape)
    if mask.any():
        a, b = r_MA[mask], r_LA[mask]
        with np.errstate(invalid="ignore", divide="ignore"):
            bad = ~((a >= low) & (a <= high) & (b >= low) & (b <= high) & (np.maximum(a, b) <= ARM_RATIO_MAX * np.minimum(a, b)))
        share = float(np.mean(bad))
        if share > MAX_IMPLAUSIBLE_LOADED:
            return (f"medial {np.nanmin(a) * 1e3:.1f}-{np.nanmax(a) * 1e3:.1f} mm, lateral {np.nanmin(b) * 1e3:.1f}-"
                    f"{np.nanmax(b) * 1e3:.1f} mm on loaded frames: out of {low * 1e3:.0f}-{high * 1e3:.0f} mm or "
                    f"unbalanced on {100 * share:.0f} % of them")
    return ""


# --------------------------------------------------------------------------- comparison


def stance_mask(time, events) -> np.ndarray:
    """Frames of the tracked foot's first stance: heel strike to the next toe off (s)."""
    t = np.asarray(time, dtype=float)
    hs = float(events.heel_strikes[0])
    later = [to for to in np.asarray(events.toe_offs, dtype=float) if to > hs]
    return (t >= hs) & (t <= (later[0] if later else t[-1]))


def compare_arms(time, F_axial, M_add, arms: ContactArms, stance=None, cfg=None) -> list[dict]:
    """Fixed vs mesh arms on one trial: arm statistics over ``stance`` and peak MCF/LCF (N) over it.

    ``F_axial``, ``M_add`` on ``time`` (N, N·m, s); ``arms`` with time stamps (interpolated onto
    ``time``); ``stance`` a boolean mask on ``time`` (all frames by default). Returns two rows,
    'fixed' and 'mesh', each with r_MA/r_LA mean/min/max (mm) and peak MCF/LCF (N).

    Example
    -------
    >>> a = ContactArms(np.array([0.016, 0.016]), np.array([0.018, 0.018]), np.zeros((2, 3)), np.zeros((2, 3)),
    ...                 np.array(["distance"] * 2), np.zeros((2, 2)), np.zeros((2, 2)), time=np.array([0.0, 1.0]))
    >>> rows = compare_arms([0.0, 1.0], [2000.0, 2000.0], [20.0, 0.0], a)
    >>> [(r["arms"], round(r["peak_MCF_N"])) for r in rows]
    [('fixed', 1500), ('mesh', 1647)]
    """
    from pipeline.contact import ContactConfig, distribute

    cfg = cfg or ContactConfig()
    t = np.asarray(time, dtype=float)
    m = np.ones(t.shape, dtype=bool) if stance is None else np.asarray(stance, dtype=bool)
    mesh = arms.at(t)
    rows = []
    for label, (r_m, r_l) in (("fixed", (np.full(t.shape, cfg.r_MA), np.full(t.shape, cfg.r_LA))), ("mesh", mesh)):
        mcf, lcf = distribute(F_axial, M_add, r_m, r_l)
        row = {"arms": label}
        for name, v in (("r_MA", r_m), ("r_LA", r_l)):
            row.update({f"{name}_mean_mm": 1e3 * float(v[m].mean()), f"{name}_min_mm": 1e3 * float(v[m].min()),
                        f"{name}_max_mm": 1e3 * float(v[m].max())})
        row.update(peak_MCF_N=float(mcf[m].max()), peak_LCF_N=float(lcf[m].max()),
                   mean_MCF_N=float(mcf[m].mean()), mean_LCF_N=float(lcf[m].mean()),
                   lateral_lift_off_fraction=float(np.mean((lcf[m] <= 0) & (np.asarray(F_axial)[m] > 0))))
        rows.append(row)
    return rows
