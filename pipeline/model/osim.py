"""Read the bodies, joints and coordinates of an OpenSim ``.osim`` model (XML).

Only what kinematics and rigid-body dynamics need is read: gravity, each body's mass,
centre of mass and inertia (Ixx Iyy Izz Ixy Ixz Iyz about the COM, body axes), its attached
meshes, and each joint's parent/child frames, coordinates and spatial transform. Forces
(muscles, ligaments, JAM contact) are ignored, so models with custom force plug-ins load too.

Both file generations are read:

- OpenSim 4 (document ``Version`` ≥ 30500): ``<JointSet>`` of joints whose
  ``socket_parent_frame`` / ``socket_child_frame`` name a body, ground, or a
  ``PhysicalOffsetFrame`` (translation + body-fixed X-Y-Z orientation in its parent) anywhere in
  the model: a joint's ``<frames>``, a body's ``<components>``, the model's ``<ComponentSet>``,
  parented to a body or to another offset frame. Socket paths are resolved as OpenSim does:
  absolute from the model (``/bodyset/femur_l/knee_frame``, ``/jointset/hip_l/femur_l_offset``),
  relative from the socket's owner (``femur_l_offset`` in a joint, ``..`` in a body's frame,
  ``../../bodyset/tibia_l/knee_frame``).
- OpenSim 3: each ``<Body>`` holds ``<Joint><CustomJoint>`` with ``parent_body``,
  ``location_in_parent``, ``orientation_in_parent`` (the parent-side frame) and
  ``location``, ``orientation`` (the child-side frame), coordinates in a ``CoordinateSet``.

Joints: CustomJoint (its SpatialTransform), WeldJoint, PinJoint, SliderJoint, UniversalJoint,
and BallJoint, GimbalJoint, FreeJoint, PlanarJoint as the CustomJoint OpenSim 4.6 builds for
them (``_STANDARD_AXES``); EllipsoidJoint and the shoulder/scapula plug-ins are refused.

The joints come in tree order (every joint after its parent body's joint, the file's order where
that allows: :func:`_tree_order`); the coordinates in OpenSim's CoordinateSet order (the file's).

A joint's pose is X_G_child = X_G_parent · X_parent_F · X_FM(q) · X_child_M⁻¹, with F and M the
joint's frames on parent and child. Poses are (R, p) pairs: R (3, 3), p (3,) in metres.

Example
-------
>>> from pipeline.paths import data_dir
>>> m = read_osim(data_dir("datasets") / "subject01/subject01_simbody.osim")
>>> m.name, len(m.bodies), m.coordinates[9].name
('subject01', 12, 'knee_angle_r')
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.model.coupling import Constant, LinearFunction, function_from_xml

log = logging.getLogger(__name__)

GROUND = "ground"
# The joints OpenSim 4.6 builds on Simbody's Ball, Gimbal, Free and Planar mobilizers, as the
# equivalent CustomJoint: (TransformAxis name, axis) per coordinate, in the joint's coordinate
# order. Ball and Gimbal: body-fixed X-Y-Z rotations (OpenSim runs Simbody with Euler angles,
# so a BallJoint's three coordinates are these angles, not a quaternion). Free: the same three
# rotations, then the translation of the child frame M in the parent frame F, along F's X, Y, Z.
# Planar: rotation about Z, translations along F's X and Y. Checked against OpenSim 4.6 body
# poses and inverse dynamics in tests/model/test_osim_joints.py.
_XYZ_ROTATIONS = (("rotation1", (1, 0, 0)), ("rotation2", (0, 1, 0)), ("rotation3", (0, 0, 1)))
_STANDARD_AXES = {
    "BallJoint": _XYZ_ROTATIONS,
    "GimbalJoint": _XYZ_ROTATIONS,
    "FreeJoint": _XYZ_ROTATIONS + (("translation1", (1, 0, 0)), ("translation2", (0, 1, 0)),
                                   ("translation3", (0, 0, 1))),
    "PlanarJoint": (("rotation3", (0, 0, 1)), ("translation1", (1, 0, 0)), ("translation2", (0, 1, 0))),
}
# Simbody's Ball and Free mobilizers (not Gimbal, Planar) have the angular velocity of M in F,
# expressed in F, as their rotational speeds, not the angles' rates; OpenSim's
# InverseDynamicsTool nonetheless sets those speeds to the time derivatives of the IK angles.
# The importer drives the angles like a CustomJoint (speeds = the angles' rates): the same
# motion, and OpenSim's own result on the equivalent CustomJoint model.
_ANGULAR_VELOCITY_SPEEDS = ("BallJoint", "FreeJoint")
_JOINT_TYPES = ("CustomJoint", "WeldJoint", "PinJoint", "SliderJoint", "FreeJoint", "BallJoint",
                "UniversalJoint", "EllipsoidJoint", "GimbalJoint", "PlanarJoint")


@dataclass(frozen=True)
class Pose:
    """A rigid transform: R (3, 3) and p (3,) of a child frame in its parent, metres."""

    R: np.ndarray
    p: np.ndarray

    @staticmethod
    def identity() -> "Pose":
        return Pose(np.eye(3), np.zeros(3))

    def __matmul__(self, other: "Pose") -> "Pose":
        return Pose(self.R @ other.R, self.R @ other.p + self.p)

    def inverse(self) -> "Pose":
        return Pose(self.R.T, -self.R.T @ self.p)


def body_fixed_xyz(angles) -> np.ndarray:
    """Rotation matrix of a body-fixed X-Y-Z sequence (OpenSim's ``orientation``), rad.

    Example
    -------
    >>> np.allclose(body_fixed_xyz([0, 0, np.pi / 2]) @ [1, 0, 0], [0, 1, 0])
    True
    """
    a, b, c = (float(v) for v in angles)
    return _rot([1, 0, 0], a) @ _rot([0, 1, 0], b) @ _rot([0, 0, 1], c)


def _rot(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@dataclass
class Mesh:
    """A mesh attached to a body: file name as in the .osim, scale factors, pose in the body."""

    file: str
    scale: np.ndarray
    pose: Pose = field(default_factory=Pose.identity)


@dataclass
class Body:
    """An OpenSim body: mass (kg), COM (m, body frame), inertia about the COM (kg m²)."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # Ixx Iyy Izz Ixy Ixz Iyz
    meshes: list[Mesh] = field(default_factory=list)


@dataclass
class Coordinate:
    """A generalized coordinate: rad if rotational, m if translational.

    ``motion_type`` is OpenSim's: 'rotational', 'translational' or 'coupled';
    ``rotational`` is True for OpenSim's rotational coordinates only.
    """

    name: str
    joint: str
    rotational: bool
    default: float
    range: tuple[float, float]
    locked: bool = False
    clamped: bool = False
    motion_type: str = "rotational"


@dataclass
class TransformAxis:
    """One of a CustomJoint's six axes: ``kind`` 'rotation' or 'translation'."""

    name: str
    kind: str
    axis: np.ndarray
    coordinates: list[str]
    function: object


@dataclass
class Joint:
    """A joint from ``parent`` body (or ground) to ``child`` body, with its F and M frames."""

    name: str
    type: str
    parent: str
    child: str
    parent_offset: Pose
    child_offset: Pose
    coordinates: list[Coordinate]
    axes: list[TransformAxis]


@dataclass
class OsimModel:
    """What the importer needs of an .osim: name, gravity (m/s², ground), bodies, joints."""

    name: str
    gravity: np.ndarray
    bodies: list[Body]
    joints: list[Joint]  # tree order: every joint after its parent body's joint
    source: Path | None = None
    listed: list[str] = field(default_factory=list)  # the joints' names in the file's order

    @property
    def coordinates(self) -> list[Coordinate]:
        """All coordinates in OpenSim's CoordinateSet order (the file's joint order, then each
        joint's listed order), whatever order :attr:`joints` is in."""
        by_name, listed = {j.name: j for j in self.joints}, set(self.listed)
        order = [by_name[n] for n in self.listed if n in by_name] + [j for j in self.joints if j.name not in listed]
        return [c for j in order for c in j.coordinates]

    def body(self, name: str) -> Body:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)


def _vec(element, tag: str, default, *, file=None) -> np.ndarray:
    text = element.findtext(tag) if element is not None else None
    if text is None or not text.split():
        return np.array(default, dtype=float)
    try:
        return np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        raise UnloaderError(f"<{tag}> of {element.get('name')!r} is not numeric: {text!r}", file=file) from None


def _bool(element, tag: str) -> bool:
    return (element.findtext(tag) or "false").strip().lower() == "true"


def read_osim(path: str | Path) -> OsimModel:
    """Parse an OpenSim 3 or 4 model file.

    Raises UnloaderError naming the file for a missing file, malformed XML, an unknown
    parent frame or an unsupported joint.
    """
    path = Path(path)
    if not path.is_file():
        raise UnloaderError("model file not found", file=path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise UnloaderError(f"not valid XML: {err}", file=path, line=err.position[0]) from None
    model = root.find("Model") if root.tag == "OpenSimDocument" else (root if root.tag == "Model" else None)
    if model is None:
        raise UnloaderError("no <Model> element: not an OpenSim model file", file=path)
    gravity = _vec(model, "gravity", [0.0, -9.80665, 0.0], file=path)
    # OpenSim 3 lists ground as a body; it is the URDF root link, not a body.
    bodies = [_read_body(b, path) for b in model.find("BodySet/objects") or [] if b.tag == "Body" and b.get("name") != GROUND]
    joint_set = model.find("JointSet/objects")
    if joint_set is not None:
        joints = _read_joints_v4(model, joint_set, path)
    else:
        joints = _read_joints_v3(model, path)
    return OsimModel(model.get("name") or path.stem, gravity, bodies, _tree_order(joints, path), path,
                     [j.name for j in joints])


def _read_body(element, path) -> Body:
    name = element.get("name")
    inertia = _vec(element, "inertia", [np.nan] * 6, file=path)
    if np.isnan(inertia).any():  # OpenSim 3: separate inertia_xx ... elements
        tags = ("inertia_xx", "inertia_yy", "inertia_zz", "inertia_xy", "inertia_xz", "inertia_yz")
        inertia = np.array([float(element.findtext(t) or 0.0) for t in tags])
    meshes = []
    for mesh in element.iter("Mesh"):
        file = (mesh.findtext("mesh_file") or "").strip()
        if file:
            meshes.append(Mesh(file, _vec(mesh, "scale_factors", [1, 1, 1], file=path)))
    for gfile in element.iter("geometry_file"):  # OpenSim 3 VisibleObject
        scale = _vec(element.find(".//VisibleObject"), "scale_factors", [1, 1, 1], file=path)
        if (gfile.text or "").strip():
            meshes.append(Mesh(gfile.text.strip(), scale))
    return Body(
        name=name,
        mass=float(element.findtext("mass") or 0.0),
        com=_vec(element, "mass_center", [0, 0, 0], file=path),
        inertia=inertia,
        meshes=meshes,
    )


def _offset_pose(frame, path) -> Pose:
    return Pose(body_fixed_xyz(_vec(frame, "orientation", [0, 0, 0], file=path)),
                _vec(frame, "translation", [0, 0, 0], file=path))


_SET_NAMES = {"BodySet": "bodyset", "JointSet": "jointset", "ComponentSet": "componentset", "ForceSet": "forceset",
              "ConstraintSet": "constraintset", "MarkerSet": "markerset", "ContactGeometrySet": "contactgeometryset",
              "ControllerSet": "controllerset", "ProbeSet": "probeset"}


@dataclass
class _Frames:
    """The model's frames by OpenSim component path ('/bodyset/femur_l', '/jointset/knee_l/femur_l_offset',
    '/bodyset/femur_l/knee_frame_f', '/componentset/frame', '/ground'): a body's or ground's name, or the
    PhysicalOffsetFrame element; ``by_name`` the offset frames by name (a path that finds nothing)."""

    paths: dict[str, object]
    by_name: dict[str, list[str]]


def _collect_frames(model) -> _Frames:
    """Every Body, Ground and PhysicalOffsetFrame of the model, keyed by its component path.

    OpenSim's path of a component is the names of its owners from the model down (the model
    itself is ``/``); property containers (``<objects>``, ``<components>``, a joint's ``<frames>``)
    carry no name and add nothing, a Set without a name attribute has its default name."""
    paths: dict[str, object] = {}
    by_name: dict[str, list[str]] = {}

    def walk(element, path: tuple[str, ...]) -> None:
        for child in element:
            name = child.get("name") or _SET_NAMES.get(child.tag)
            here = path + (name,) if name else path
            if child.tag in ("Body", "Ground") and name:
                paths["/" + "/".join(here)] = GROUND if child.tag == "Ground" else name
            elif child.tag == "PhysicalOffsetFrame" and name:
                paths["/" + "/".join(here)] = child
                by_name.setdefault(name, []).append("/" + "/".join(here))
            walk(child, here)

    walk(model, ())
    paths.setdefault("/ground", GROUND)
    return _Frames(paths, by_name)


def _join_path(ref: str, owner: str) -> str:
    """The absolute component path of socket path ``ref`` of the component at ``owner`` (OpenSim:
    an absolute path from the model, a relative one from the socket's owner, '..' its owner)."""
    parts = [] if ref.startswith("/") else owner.strip("/").split("/")
    for part in ref.split("/"):
        if part in ("", "."):
            continue
        if part == "..":
            if parts:
                parts.pop()
        else:
            parts.append(part)
    return "/" + "/".join(p for p in parts if p)


def _resolve_frame(ref: str, owner: str, frames: _Frames, path, depth: int = 0) -> tuple[str, Pose]:
    """(body name, pose of the frame in that body) for socket path ``ref`` of the component at
    component path ``owner`` (see :func:`_join_path`); an offset frame's own parent path is
    resolved from the frame.

    A path that names no frame of the model is taken by its last name, as files written before
    socket paths did (``../bodyset/pelvis``, ``pelvis``): a body for a path through ``bodyset``,
    else the offset frame of that name (one of the owner's own if several), else a body name
    (checked by :func:`_tree_order`)."""
    if depth > 20:
        raise UnloaderError(f"frame {ref!r} nests too deeply (cycle?)", file=path)
    ref = ref.strip()
    if not ref:
        return "", Pose.identity()  # no parent named (refused by _tree_order)
    target = _join_path(ref, owner)
    found = frames.paths.get(target)
    last = ref.rstrip("/").split("/")[-1]
    if found is None and ref in ("ground", "..", "/ground"):
        return GROUND, Pose.identity()
    if found is None and "bodyset" not in ref.split("/"):
        target = _frame_by_name(last, owner, frames)
        found = frames.paths.get(target) if target else None
    if found is None:
        return last, Pose.identity()  # a bare body name (checked by _tree_order)
    if isinstance(found, str):
        return found, Pose.identity()
    body, pose = _resolve_frame(found.findtext("socket_parent") or "", target, frames, path, depth + 1)
    return body, pose @ _offset_pose(found, path)


def _frame_by_name(name: str, owner: str, frames: _Frames) -> str | None:
    """Path of the offset frame called ``name``: the only one, or the only one within the owner's
    joint or body (its first two path names)."""
    paths = frames.by_name.get(name, [])
    if len(paths) > 1:
        top = owner.strip("/").split("/")[:2]
        paths = [p for p in paths if p.strip("/").split("/")[:2] == top]
    return paths[0] if len(paths) == 1 else None


def _read_coordinates(holder, joint_name: str, path) -> list[Coordinate]:
    coords = []
    for c in holder.iter("Coordinate") if holder is not None else []:
        rng = _vec(c, "range", [-np.inf, np.inf], file=path)
        motion = (c.findtext("motion_type") or "rotational").strip().lower()
        coords.append(Coordinate(
            name=c.get("name"),
            joint=joint_name,
            rotational=motion == "rotational",  # refined from the joint's axes later
            motion_type=motion,
            default=float(c.findtext("default_value") or 0.0),
            range=(float(rng[0]), float(rng[1])),
            locked=_bool(c, "locked"),
            clamped=_bool(c, "clamped"),
        ))
    return coords


def _axis_function(element, joint_name: str, axis_name: str, path):
    """The TransformAxis function, an unsupported one refused naming the joint and axis."""
    try:
        return function_from_xml(element, file=path)
    except UnloaderError as err:
        raise UnloaderError(f"joint {joint_name!r} axis {axis_name}: {err.message}", file=path) from None


def _read_axes(joint, path) -> list[TransformAxis]:
    axes = []
    st = joint.find("SpatialTransform")
    if st is None:
        return axes
    for ta in st.findall("TransformAxis"):
        name = ta.get("name")
        function = None
        for child in ta:
            if child.tag not in ("coordinates", "axis") and len(child.tag) and child.tag[0].isupper():
                function = _axis_function(child, joint.get("name"), name, path)
        if function is None:
            holder = ta.find("function")  # OpenSim 3: <function><LinearFunction>...
            function = (_axis_function(list(holder)[0], joint.get("name"), name, path)
                        if holder is not None and len(holder) else Constant(0.0))
        coords = (ta.findtext("coordinates") or "").split()
        axes.append(TransformAxis(
            name=name,
            kind="rotation" if name.startswith("rotation") else "translation",
            axis=_vec(ta, "axis", [0, 0, 1], file=path),
            coordinates=coords,
            function=function if coords or isinstance(function, Constant) else _constant_of(function),
        ))
    return axes


def _constant_of(function) -> Constant:
    """An axis with no coordinate: its function of nothing is a constant f(0)."""
    return Constant(float(function.value(0.0)))


def _standard_axes(jtype: str, coords: list[Coordinate], joint_name: str, path) -> list[TransformAxis]:
    """The spatial transform OpenSim builds for the non-custom joints used in gait models."""
    names = [c.name for c in coords]
    ident = LinearFunction(1.0, 0.0)
    if jtype == "WeldJoint":
        return []
    if jtype == "PinJoint":
        return [TransformAxis("rotation1", "rotation", np.array([0.0, 0, 1]), names[:1], ident)]
    if jtype == "SliderJoint":
        return [TransformAxis("translation1", "translation", np.array([1.0, 0, 0]), names[:1], ident)]
    if jtype == "UniversalJoint":
        return [TransformAxis("rotation1", "rotation", np.array([1.0, 0, 0]), names[:1], ident),
                TransformAxis("rotation2", "rotation", np.array([0.0, 1, 0]), names[1:2], ident)]
    if jtype in _STANDARD_AXES:
        layout = _STANDARD_AXES[jtype]
        if len(names) != len(layout):
            raise UnloaderError(f"joint {joint_name!r}: a {jtype} has {len(layout)} coordinates, "
                                f"this one {len(names)}", file=path)
        return [TransformAxis(label, "rotation" if label.startswith("rotation") else "translation",
                              np.array(axis, float), [coord], ident)
                for (label, axis), coord in zip(layout, names)]
    raise UnloaderError(f"joint {joint_name!r}: {jtype} is not supported (use a CustomJoint)", file=path)


def _finish_joint(name, jtype, parent, child, parent_offset, child_offset, coords, axes, path) -> Joint:
    if jtype != "CustomJoint":
        axes = _standard_axes(jtype, coords, name, path)
    if jtype in _ANGULAR_VELOCITY_SPEEDS:
        log.warning("%s: joint %r: %s read as body-fixed X-Y-Z angles moving like a CustomJoint; OpenSim's "
                    "InverseDynamicsTool takes the angles' rates as its angular velocity instead, so OpenSim's "
                    "moments of the joints %s differ from these", path, name, jtype,
                    "of the whole model" if parent == GROUND else f"from ground to {child!r}")
    for c in coords:
        c.motion_type = _motion_type(c.name, axes, c.motion_type)
        c.rotational = c.motion_type == "rotational"
    return Joint(name, jtype, parent, child, parent_offset, child_offset, coords, axes)


def _motion_type(name: str, axes: list[TransformAxis], declared: str) -> str:
    """OpenSim's Coordinate motion type: 'rotational' ('translational') when the coordinate
    drives a rotation (translation) axis through a LinearFunction, else 'coupled' (e.g. a
    coordinate that acts only through splines). OpenSim 4.6 converts only rotational
    coordinates between degrees and radians in .mot files (checked against OpenSim 4.6 for
    all 75 coordinates of subject01 and lenhart2015)."""
    linear = [a.kind for a in axes if name in a.coordinates and isinstance(a.function, LinearFunction)]
    if "rotation" in linear:
        return "rotational"
    if "translation" in linear:
        return "translational"
    return "coupled" if any(name in a.coordinates for a in axes) else declared


def _read_joints_v4(model, joint_set, path) -> list[Joint]:
    frames = _collect_frames(model)
    set_name = model.find("JointSet").get("name") or "jointset"
    joints = []
    for j in joint_set:
        if j.tag not in _JOINT_TYPES:
            raise UnloaderError(f"joint {j.get('name')!r}: unsupported joint type <{j.tag}>", file=path)
        owner = f"/{set_name}/{j.get('name')}"
        parent, parent_offset = _resolve_frame(j.findtext("socket_parent_frame") or "", owner, frames, path)
        child, child_offset = _resolve_frame(j.findtext("socket_child_frame") or "", owner, frames, path)
        coords = _read_coordinates(j.find("coordinates"), j.get("name"), path)
        joints.append(_finish_joint(j.get("name"), j.tag, parent, child, parent_offset, child_offset,
                                    coords, _read_axes(j, path), path))
    return joints


def _read_joints_v3(model, path) -> list[Joint]:
    joints = []
    for body in model.find("BodySet/objects") or []:
        holder = body.find("Joint")
        if holder is None or not len(holder):
            continue
        j = list(holder)[0]
        if j.tag not in _JOINT_TYPES:
            raise UnloaderError(f"joint {j.get('name')!r}: unsupported joint type <{j.tag}>", file=path)
        if _bool(j, "reverse"):
            raise UnloaderError(f"joint {j.get('name')!r}: reversed joints are not supported", file=path)
        parent = (j.findtext("parent_body") or GROUND).strip()
        parent_offset = Pose(body_fixed_xyz(_vec(j, "orientation_in_parent", [0, 0, 0], file=path)),
                             _vec(j, "location_in_parent", [0, 0, 0], file=path))
        child_offset = Pose(body_fixed_xyz(_vec(j, "orientation", [0, 0, 0], file=path)),
                            _vec(j, "location", [0, 0, 0], file=path))
        coords = _read_coordinates(j.find("CoordinateSet"), j.get("name"), path)
        joints.append(_finish_joint(j.get("name"), j.tag, parent, body.get("name"), parent_offset,
                                    child_offset, coords, _read_axes(j, path), path))
    return joints


def _tree_order(joints: list[Joint], path) -> list[Joint]:
    """The joints in tree order: every joint after the joint of its parent body (OpenSim accepts
    any order in the file: a JointSet edited by a script, an OpenSim 3 BodySet out of order).

    Stable: a joint comes as early as its listed place allows, so a file already in tree order
    keeps its order. Checks the joints form a tree rooted at ground."""
    children = [j.child for j in joints]
    if len(set(children)) != len(children):
        raise UnloaderError("a body is the child of two joints (closed loop): not supported", file=path)
    known = {GROUND} | set(children)
    for j in joints:
        if j.parent not in known:
            raise UnloaderError(f"joint {j.name!r}: parent frame {j.parent!r} is not a body", file=path)
    ordered = [joints[k] for k in tree_order_indices([(j.parent, j.child) for j in joints])]
    if len(ordered) != len(joints):
        cut = sorted({j.name for j in joints} - {j.name for j in ordered})
        raise UnloaderError(f"joints {', '.join(cut)} are not connected to ground (a loop of bodies)", file=path)
    return ordered


def tree_order_indices(links: list[tuple[str, str]]) -> list[int]:
    """Indices of the (parent body, child body) ``links`` in tree order from ground: each after
    the link whose child is its parent, otherwise in listed order (the earliest listed link whose
    parent is placed comes next). Links not connected to ground are left out.

    Example
    -------
    >>> tree_order_indices([("femur", "tibia"), ("ground", "pelvis"), ("pelvis", "femur"), ("pelvis", "torso")])
    [1, 2, 0, 3]
    """
    import heapq

    below: dict[str, list[int]] = {}
    for k, (parent, _) in enumerate(links):
        below.setdefault(parent, []).append(k)
    ready = list(below.pop(GROUND, []))
    heapq.heapify(ready)
    ordered = []
    while ready:
        k = heapq.heappop(ready)
        ordered.append(k)
        for child in below.pop(links[k][1], []):
            heapq.heappush(ready, child)
    return ordered
