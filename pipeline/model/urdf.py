"""OpenSim model → URDF + sidecar JSON (what URDF cannot say).

Joint chains (one Pinocchio 1-DOF joint per moving axis, massless links between):

- CustomJoint: parent body → (fixed offset to the joint's parent frame F) → the three
  translations as prismatic joints along their axes (expressed in F; Simbody's
  FunctionBased mobilizer translates in F before it rotates) → the three rotations as
  revolute joints about their axes, body-fixed, in listed order → (fixed offset M → child
  body). An axis driven by f(q) = q is the joint named exactly as the coordinate; f(q) = −q
  is that joint about the reversed axis; any other function of a coordinate (the knee's
  spline of ``knee_angle_r``) is a *dependent* joint named ``<joint>_translation_x|y|z``
  (1st/2nd/3rd listed translation) or ``<joint>_rotation_1|2|3`` whose value f(q) the
  sidecar defines; a constant is a fixed offset (zero constants vanish).
- The ground–pelvis CustomJoint keeps its six coordinates as six 1-DOF joints
  (translations then rotations), so RNEA's generalized forces map 1:1 onto OpenSim's
  ``pelvis_tx_force`` … ``pelvis_tilt_moment``.
- WeldJoint → fixed; PinJoint → revolute about F's z; SliderJoint → prismatic along x.
- A coordinate that drives no axis directly (only through splines, e.g. lenhart2015's
  ``knee_flex_l``) gets a *carrier*: a revolute/prismatic joint of that name on a massless
  leaf link, so q and v still hold the coordinate; it moves nothing and RNEA gives it
  zero force (the coupled joints carry it: see ``coordinate_forces``).

Frames: Pinocchio's world is OpenSim's ground (Y up), no change of frame. Gravity is
stored in the sidecar as written in the .osim and set explicitly by the loader.

Bodies: each OpenSim body is a URDF link of the same name with mass, COM and the inertia
about the COM (Ixx Iyy Izz Ixy Ixz Iyz, body axes).

Example
-------
>>> import tempfile
>>> from pipeline.paths import data_dir
>>> with tempfile.TemporaryDirectory() as tmp:
...     urdf = import_osim(data_dir("datasets") / "subject01/subject01_simbody.osim", tmp)
...     urdf.name, urdf.with_suffix(".sidecar.json").name
('subject01.urdf', 'subject01.sidecar.json')
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.files import atomic_write_text
from pipeline.model.coupling import Constant, is_identity, is_negation
from pipeline.model.osim import GROUND, Joint, OsimModel, Pose, _rot, read_osim

SIDECAR_FORMAT = "unloader-model-sidecar"
SIDECAR_VERSION = 1
_XYZ = {1: "x", 2: "y", 3: "z"}


@dataclass
class UJoint:
    """A URDF joint: type 'revolute' | 'prismatic' | 'fixed', origin in the parent link."""

    name: str
    type: str
    parent: str
    child: str
    origin: Pose
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    limits: tuple[float, float] = (-1e3, 1e3)


@dataclass
class ULink:
    """A URDF link; ``inertial`` is (mass, com, I6) or None for a massless link."""

    name: str
    inertial: tuple | None = None
    visuals: list = field(default_factory=list)  # (filename, scale (3,), Pose)
    collisions: list = field(default_factory=list)  # (filename, scale (3,), Pose)


@dataclass
class AddedDof:
    """An extra revolute joint not in the .osim (e.g. subject01's ``knee_adduction_r``),
    inserted between a joint's child frame and its child body, about ``axis`` (child body
    frame) through ``point`` (child body frame, m). It is 0 unless prescribed, so the
    model equals the OpenSim model when it is 0."""

    name: str
    joint: str
    axis: tuple
    point: tuple
    limits: tuple = (-0.5, 0.5)
    doc: str = ""


@dataclass
class Chain:
    """Everything written to the URDF and the sidecar."""

    links: list[ULink] = field(default_factory=list)
    joints: list[UJoint] = field(default_factory=list)
    coordinates: list[dict] = field(default_factory=list)
    coupled: list[dict] = field(default_factory=list)
    added: list[dict] = field(default_factory=list)


def _unit(axis) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    norm = np.linalg.norm(axis)
    if norm == 0:
        raise UnloaderError("a transform axis is the zero vector")
    return axis / norm


def build_chain(model: OsimModel, *, mesh_map: dict | None = None, added: list[AddedDof] = ()) -> Chain:
    """Turn the OpenSim joints into URDF links and 1-DOF joints (see module docstring)."""
    chain = Chain(links=[ULink(GROUND)])
    mesh_map = mesh_map or {}
    for body in model.bodies:
        visuals = [(mesh_map[m.file], m.scale, m.pose) for m in body.meshes if m.file in mesh_map]
        chain.links.append(ULink(body.name, (body.mass, body.com, body.inertia), visuals))
    coords = {c.name: c for c in model.coordinates}
    carried = set()
    for joint in model.joints:
        extra = [a for a in added if a.joint == joint.name]
        carried |= _add_joint(chain, joint, coords, extra)
    for c in model.coordinates:
        joint = next(j for j in model.joints if j.name == c.joint)
        if c.name not in carried:
            _add_carrier(chain, joint, c)
        chain.coordinates.append({
            "name": c.name, "pinocchio_joint": c.name, "osim_joint": c.joint,
            "rotational": c.rotational, "motion_type": c.motion_type,
            "default": c.default, "range": list(c.range), "locked": c.locked, "clamped": c.clamped,
            "carrier": "axis" if c.name in carried else "leaf",
        })
    return chain


def _add_joint(chain: Chain, joint: Joint, coords: dict, added: list[AddedDof]) -> set[str]:
    """Append the chain of one OpenSim joint; return the coordinates it carries directly."""
    carried: set[str] = set()
    parent, pending = joint.parent, joint.parent_offset
    moving = _moving_axes(joint, coords)
    # Constant translations commute with the other translations (all in F): fold them into F.
    for a in joint.axes:
        if a.kind == "translation" and not a.coordinates and isinstance(a.function, Constant):
            pending = pending @ Pose(np.eye(3), float(a.function.constant) * _unit(a.axis))
    for step in moving:
        if step["fixed_rotation"] is not None:
            pending = pending @ Pose(step["fixed_rotation"], np.zeros(3))
            continue
        link = f"{step['name']}_link"
        chain.links.append(ULink(link))
        chain.joints.append(UJoint(step["name"], step["type"], parent, link, pending, step["axis"],
                                   step["limits"]))
        parent, pending = link, Pose.identity()
        if step["coupled"] is None:
            carried.add(step["name"])
        else:
            chain.coupled.append(step["coupled"])
    to_child = joint.child_offset.inverse()
    for dof in added:
        point = np.asarray(dof.point, float)
        link = f"{dof.name}_link"
        chain.links.append(ULink(link))
        chain.joints.append(UJoint(dof.name, "revolute", parent, link,
                                   pending @ to_child @ Pose(np.eye(3), point), _unit(dof.axis), dof.limits))
        chain.added.append({"name": dof.name, "osim_joint": joint.name, "axis_in_child": list(map(float, dof.axis)),
                            "point_in_child": point.tolist(), "rotational": True, "default": 0.0, "doc": dof.doc})
        parent, pending, to_child = link, Pose.identity(), Pose(np.eye(3), -point)
    name = joint.name if not moving or all(s["fixed_rotation"] is not None for s in moving) else f"{joint.name}_child"
    chain.joints.append(UJoint(name, "fixed", parent, joint.child, pending @ to_child))
    return carried


def _moving_axes(joint: Joint, coords: dict) -> list[dict]:
    """The joint's axes in Simbody's order (translations, then rotations) as chain steps."""
    steps = []
    ordered = [a for a in joint.axes if a.kind == "translation"] + [a for a in joint.axes if a.kind == "rotation"]
    for a in ordered:
        index = int(a.name[-1]) if a.name[-1].isdigit() else 0
        if not a.coordinates:
            value = float(a.function.constant)
            if a.kind == "rotation" and value != 0.0:
                steps.append({"fixed_rotation": _rot(_unit(a.axis), value)})
            continue
        if len(a.coordinates) != 1:
            raise UnloaderError(f"joint {joint.name!r} axis {a.name}: functions of several coordinates "
                                "are not supported")
        cname = a.coordinates[0]
        if cname not in coords:
            raise UnloaderError(f"joint {joint.name!r} axis {a.name}: unknown coordinate {cname!r}")
        jtype = "revolute" if a.kind == "rotation" else "prismatic"
        axis = _unit(a.axis)
        step = {"fixed_rotation": None, "type": jtype, "axis": axis, "coupled": None}
        if is_identity(a.function) or is_negation(a.function):
            step["name"] = cname
            step["axis"] = axis if is_identity(a.function) else -axis
            step["limits"] = _limits(coords[cname].range)
        else:
            suffix = f"translation_{_XYZ.get(index, index)}" if a.kind == "translation" else f"rotation_{index}"
            step["name"] = f"{joint.name}_{suffix}"
            step["limits"] = (-1e3, 1e3)
            step["coupled"] = {"joint": step["name"], "coordinate": cname, "osim_joint": joint.name,
                               "axis_name": a.name, "kind": a.kind, "axis": axis.tolist(),
                               "function": a.function.to_dict()}
        steps.append(step)
    names = [s["name"] for s in steps if s.get("fixed_rotation") is None]
    if len(set(names)) != len(names):
        raise UnloaderError(f"joint {joint.name!r}: a coordinate drives two axes directly")
    return steps


def _limits(rng) -> tuple[float, float]:
    lo, hi = rng
    return (lo if np.isfinite(lo) else -1e3, hi if np.isfinite(hi) else 1e3)


def _add_carrier(chain: Chain, joint: Joint, coord) -> None:
    link = f"{coord.name}_carrier"
    chain.links.append(ULink(link))
    drives_rotation = any(coord.name in a.coordinates and a.kind == "rotation" for a in joint.axes)
    jtype = "revolute" if drives_rotation else "prismatic"
    chain.joints.append(UJoint(coord.name, jtype, joint.parent, link, joint.parent_offset,
                               np.array([0.0, 0.0, 1.0]), _limits(coord.range)))


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _rpy(R: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    import pinocchio as pin

    return pin.rpy.matrixToRpy(np.asarray(R, dtype=float))


def _origin(parent_el, pose: Pose) -> None:
    ET.SubElement(parent_el, "origin", xyz=_fmt(pose.p), rpy=_fmt(_rpy(pose.R)))


def urdf_xml(name: str, chain: Chain) -> ET.ElementTree:
    """The URDF document of a chain."""
    robot = ET.Element("robot", name=name)
    for link in chain.links:
        el = ET.SubElement(robot, "link", name=link.name)
        if link.inertial is not None:
            mass, com, I = link.inertial
            inertial = ET.SubElement(el, "inertial")
            ET.SubElement(inertial, "origin", xyz=_fmt(com), rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=repr(float(mass)))
            ET.SubElement(inertial, "inertia", ixx=repr(float(I[0])), iyy=repr(float(I[1])), izz=repr(float(I[2])),
                          ixy=repr(float(I[3])), ixz=repr(float(I[4])), iyz=repr(float(I[5])))
        for kind, items in (("visual", link.visuals), ("collision", link.collisions)):
            for k, (filename, scale, pose) in enumerate(items):
                item = ET.SubElement(el, kind, name=f"{link.name}_{kind}_{k}")
                _origin(item, pose)
                geometry = ET.SubElement(item, "geometry")
                ET.SubElement(geometry, "mesh", filename=filename, scale=_fmt(scale))
    for joint in chain.joints:
        el = ET.SubElement(robot, "joint", name=joint.name, type=joint.type)
        _origin(el, joint.origin)
        ET.SubElement(el, "parent", link=joint.parent)
        ET.SubElement(el, "child", link=joint.child)
        if joint.type != "fixed":
            ET.SubElement(el, "axis", xyz=_fmt(joint.axis))
            lo, hi = joint.limits
            ET.SubElement(el, "limit", lower=repr(float(lo)), upper=repr(float(hi)), effort="1e6", velocity="1e3")
    tree = ET.ElementTree(robot)
    ET.indent(tree)
    return tree


def sidecar_dict(model: OsimModel, chain: Chain, name: str, extra: dict | None = None) -> dict:
    """The sidecar: coordinates, coupled joints, body → link map and gravity."""
    document = {
        "format": SIDECAR_FORMAT,
        "version": SIDECAR_VERSION,
        "name": name,
        "source": str(model.source.name) if model.source else None,
        "gravity": [float(g) for g in model.gravity],
        "gravity_note": "m/s^2 in OpenSim ground = Pinocchio world (Y up), as written in the .osim",
        "conventions": ("one 1-DOF Pinocchio joint per OpenSim coordinate, named as the coordinate "
                        "(ground-pelvis: 6 joints, translations then rotations); 'coupled' joints are "
                        "dependent: q = function(coordinate); units rad, m; body link = OpenSim body frame"),
        "coordinates": chain.coordinates,
        "coupled": chain.coupled,
        "added_dofs": chain.added,
        "bodies": {b.name: {"link": b.name, "mass": float(b.mass)} for b in model.bodies},
        "joints": joints_section(model),
    }
    document.update(extra or {})
    return document


def _pose_dict(pose: Pose) -> dict:
    return {"rotation": np.asarray(pose.R, float).tolist(), "translation": np.asarray(pose.p, float).tolist()}


def joints_section(model: OsimModel) -> list[dict]:
    """The .osim's joint tree as plain data (tree order): type, parent and child bodies, the
    frames F (in the parent body) and M (in the child body), coordinates and transform axes
    (axis in F, coordinates, OpenSim function). :mod:`pipeline.model.knee` finds the knees here."""
    return [{
        "name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
        "parent_frame": _pose_dict(j.parent_offset), "child_frame": _pose_dict(j.child_offset),
        "coordinates": [c.name for c in j.coordinates],
        "axes": [{"name": a.name, "kind": a.kind, "axis": np.asarray(a.axis, float).tolist(),
                  "coordinates": list(a.coordinates), "function": a.function.to_dict()} for a in j.axes],
    } for j in model.joints]


def write_model(model: OsimModel, out_dir: str | Path, name: str, *, mesh_map: dict | None = None,
                added: list[AddedDof] = (), extra: dict | None = None, geometry: dict | None = None) -> Path:
    """Write ``out_dir/name.urdf`` and ``out_dir/name.sidecar.json``; return the URDF path.

    ``mesh_map`` maps the .osim's mesh file names to URDF mesh URIs (visuals as in the
    .osim); ``geometry`` maps a body name to extra ``{"visual": [...], "collision": [...]}``
    lists of (URI, scale (3,), Pose in the body); ``added`` inserts extra DOFs;
    ``extra`` adds top-level sidecar entries (e.g. the ``knee`` section).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    chain = build_chain(model, mesh_map=mesh_map, added=added)
    links = {link.name: link for link in chain.links}
    for body, items in (geometry or {}).items():
        links[body].visuals.extend(items.get("visual", []))
        links[body].collisions.extend(items.get("collision", []))
    urdf = out_dir / f"{name}.urdf"
    text = ET.tostring(urdf_xml(name, chain).getroot(), encoding="unicode", xml_declaration=True)
    atomic_write_text(urdf, text)
    sidecar = out_dir / f"{name}.sidecar.json"
    atomic_write_text(sidecar, json.dumps(sidecar_dict(model, chain, name, extra), indent=1) + "\n")
    return urdf


def convert_osim_meshes(model: OsimModel, search: list[Path], out_dir: Path, uri_prefix: str, *,
                        max_faces: int | None = 6000, aliases: dict | None = None) -> dict:
    """Convert every mesh the .osim names that is found in ``search`` to ``out_dir/<stem>.stl``.

    Returns {osim mesh file: URI} (URI = ``uri_prefix + <stem>.stl``). Meshes not found are
    skipped (OpenSim itself only warns about them). .vtp needs ``vtk``.
    """
    from pipeline.model.meshes import decimate, read_mesh

    mesh_map = {}
    aliases = aliases or {}
    for body in model.bodies:
        for mesh in body.meshes:
            names = (mesh.file, aliases.get(mesh.file, mesh.file), Path(mesh.file).with_suffix(".stl").name)
            candidates = [Path(base) / f for base in search for f in names
                          if Path(base).resolve() in (Path(base) / f).resolve().parents]  # only inside the search folders
            if mesh.file in mesh_map:
                continue
            converted = _first_readable_mesh([c for c in candidates if c.is_file()], read_mesh)
            if converted is None:
                continue
            if max_faces:
                converted = decimate(converted, max_faces)
            stl = Path(mesh.file).with_suffix(".stl").name
            out_dir.mkdir(parents=True, exist_ok=True)
            converted.export(out_dir / stl, file_type="stl")
            mesh_map[mesh.file] = uri_prefix + stl
    return mesh_map


def shipped_geometry_dir() -> Path:
    """``models/geometry/``: display meshes (STL) of OpenSim's generic and Rajagopal bodies,
    the fallback for meshes a model's own ``Geometry/`` folder lacks (``models/make_geometry.py``)."""
    from pipeline.paths import data_dir

    return data_dir("models") / "geometry"


def _first_readable_mesh(paths: list[Path], read_mesh):
    """The first of ``paths`` that can be read (a .vtp without ``vtk`` falls through to the next)."""
    for path in paths:
        try:
            return read_mesh(path)
        except UnloaderError:
            continue
    return None


def model_file_stem(name: str) -> str:
    """A safe file name stem for a model name: a trailing ``.osim`` dropped, anything but letters,
    digits, ``_ - .`` replaced by ``_`` (a name inside a file never steers a write elsewhere).

    Example
    -------
    >>> model_file_stem("Rajagopal_no_arms-scaled_x0.osim"), model_file_stem("../../x y")
    ('Rajagopal_no_arms-scaled_x0', 'x_y')
    """
    import re

    stem = re.sub(r"\.osim$", "", name.strip(), flags=re.IGNORECASE)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem).strip("._") or "model"
    return stem


def import_osim(osim_path: str | Path, out_dir: str | Path, *, name: str | None = None,
                geometry_dirs: list[str | Path] | None = None, knee_meshes: bool = True) -> Path:
    """Convert an OpenSim 3 or 4 ``.osim`` into ``out_dir/NAME.urdf`` + ``NAME.sidecar.json``.

    NAME defaults to the model's name in the file (made a safe file stem: :func:`model_file_stem`).
    The meshes the .osim names are looked up in ``geometry_dirs``, converted to STL under
    ``out_dir/meshes/`` and referenced as ``package://<out_dir name>/meshes/…`` (.vtp needs the
    ``vtk`` package); a mesh not found there (or a .vtp without ``vtk``) is taken from the
    shipped display meshes (:func:`shipped_geometry_dir`, OpenSim's generic and Rajagopal
    bodies) when they have it. With ``knee_meshes`` every knee found by structure
    (:mod:`pipeline.model.knee`) gets the MR-derived lenhart2015 femur and tibia surfaces,
    mirrored for a left knee, registered at the knee joint frame and scaled to the femur length
    (:func:`pipeline.model.meshes.knee_mesh_geometry`): the collision surfaces the mesh contact
    arms use. Returns the URDF path.

    An unexpected exception while building (a KeyError, ValueError, ... of a model this code does
    not foresee) becomes one UnloaderError naming the file, as ``unloader run`` says it.
    """
    try:
        return _import_osim(osim_path, out_dir, name=name, geometry_dirs=geometry_dirs, knee_meshes=knee_meshes)
    except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
        reason = f"{type(exc).__name__} {exc}" if isinstance(exc, (KeyError, IndexError)) else str(exc)
        raise UnloaderError(f"cannot build the model: {reason.splitlines()[0] if reason else type(exc).__name__}",
                            file=osim_path) from None


def _import_osim(osim_path, out_dir, *, name, geometry_dirs, knee_meshes) -> Path:
    model = read_osim(osim_path)
    out_dir = Path(out_dir)
    name = model_file_stem(name or model.name)
    search = [Path(d) for d in geometry_dirs or []] + [shipped_geometry_dir()]  # shipped: display fallback
    mesh_map = convert_osim_meshes(model, search, out_dir / "meshes", f"package://{out_dir.name}/meshes/")
    geometry = None
    if knee_meshes:
        from pipeline.model.meshes import knee_mesh_geometry

        geometry = knee_mesh_geometry(sidecar_dict(model, build_chain(model), name), out_dir / "meshes",
                                      f"package://{out_dir.name}/meshes/")
    return write_model(model, out_dir, name, mesh_map=mesh_map, geometry=geometry)
