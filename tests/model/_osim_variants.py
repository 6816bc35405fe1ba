"""OpenSim models made from subject01_simbody.osim by substituting a joint type or a function type.

Each variant is a valid OpenSim 4.6 model (the tests load it with ``import opensim``):

- ``ncs``: every SimmSpline written as ``NaturalCubicSpline`` (the red team's ``sed``).
- ``gcv``: every SimmSpline of ≥ 6 knots written as a ``GCVSpline`` of ``half_order`` 3 (quintic,
  OpenSim's default) and of 4-5 knots as ``half_order`` 2 (cubic); the 2-knot splines stay.
- ``ball`` / ``gimbal``: the lumbar ``back`` CustomJoint as a BallJoint / GimbalJoint whose three
  coordinates, in order, are lumbar_bending, lumbar_rotation, lumbar_extension (OpenSim's X, Y, Z).
- ``free``: ``ground_pelvis`` as a FreeJoint: pelvis_list, pelvis_rotation, pelvis_tilt (X, Y, Z
  rotations), pelvis_tx, pelvis_ty, pelvis_tz.
- ``planar``: ``ground_pelvis`` as a PlanarJoint: pelvis_tilt, pelvis_tx, pelvis_ty (the other three
  pelvis coordinates are dropped).
- ``custom_xyz``: the original CustomJoints ``back`` and ``ground_pelvis`` with their rotation axes
  put in the X, Y, Z order of ``ball`` and ``free`` (same coordinates on the same axes): the CustomJoint
  model that ``all`` must equal exactly; ``custom_back_xyz`` (only ``back``) for ``ball``,
  ``custom_pelvis_xyz`` (only ``ground_pelvis``) for ``free``.
- ``all``: ``ncs`` with ``ball`` and ``free`` in one model.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SUBJECT01 = ROOT / "datasets" / "subject01" / "subject01_simbody.osim"

BACK_XYZ = ["lumbar_bending", "lumbar_rotation", "lumbar_extension"]
PELVIS_XYZ = ["pelvis_list", "pelvis_rotation", "pelvis_tilt", "pelvis_tx", "pelvis_ty", "pelvis_tz"]
PELVIS_PLANAR = ["pelvis_tilt", "pelvis_tx", "pelvis_ty"]
VARIANTS = ("ncs", "gcv", "ball", "gimbal", "free", "planar", "custom_xyz", "custom_back_xyz", "custom_pelvis_xyz",
            "all")


def _joint(model, name: str):
    joints = model.find("JointSet/objects")
    for index, joint in enumerate(joints):
        if joint.get("name") == name:
            return joints, index, joint
    raise KeyError(name)


def _as_joint_type(model, name: str, jtype: str, order: list[str]) -> None:
    """Replace CustomJoint ``name`` by an OpenSim ``jtype`` with coordinates ``order`` (kept
    from the CustomJoint: ranges, defaults, locks), same frames and sockets."""
    joints, index, old = _joint(model, name)
    new = ET.Element(jtype, name=name)
    for tag in ("socket_parent_frame", "socket_child_frame"):
        new.append(copy.deepcopy(old.find(tag)))
    coords = {c.get("name"): c for c in old.find("coordinates")}
    holder = ET.SubElement(new, "coordinates")
    for cname in order:
        holder.append(copy.deepcopy(coords[cname]))
    if old.find("frames") is not None:
        new.append(copy.deepcopy(old.find("frames")))
    joints.remove(old)
    joints.insert(index, new)


def _rotations_xyz(model, name: str, order: list[str]) -> None:
    """Give CustomJoint ``name``'s rotation1..3 the axes X, Y, Z driven by ``order[:3]``
    (identity functions, as in subject01) and list its coordinates in ``order``."""
    _, _, joint = _joint(model, name)
    axes = {ta.get("name"): ta for ta in joint.find("SpatialTransform")}
    for k, (cname, axis) in enumerate(zip(order[:3], ("1 0 0", "0 1 0", "0 0 1"))):
        ta = axes[f"rotation{k + 1}"]
        ta.find("coordinates").text = cname
        ta.find("axis").text = axis
    holder = joint.find("coordinates")
    coords = {c.get("name"): c for c in holder}
    for c in list(holder):
        holder.remove(c)
    for cname in order:
        holder.append(coords[cname])


def _splines_as(model, tag_for_knots) -> None:
    for holder in model.iter():
        for k, child in enumerate(list(holder)):
            if child.tag != "SimmSpline":
                continue
            n = len(child.findtext("x").split())
            tag, extra = tag_for_knots(n)
            if tag is None:
                continue
            new = ET.Element(tag, child.attrib)
            for key, value in extra:
                ET.SubElement(new, key).text = value
            for part in child:
                new.append(copy.deepcopy(part))
            holder.remove(child)
            holder.insert(k, new)


def _gcv(n: int):
    if n >= 6:
        return "GCVSpline", [("half_order", "3")]
    if n >= 4:
        return "GCVSpline", [("half_order", "2")]
    return None, []


def write_variant(kind: str, out: Path) -> Path:
    """Write variant ``kind`` of subject01_simbody.osim to ``out`` (a file path); return it."""
    tree = ET.parse(SUBJECT01)
    model = tree.getroot().find("Model")
    if kind in ("ncs", "all"):
        _splines_as(model, lambda n: ("NaturalCubicSpline", []))
    if kind == "gcv":
        _splines_as(model, _gcv)
    if kind in ("ball", "all"):
        _as_joint_type(model, "back", "BallJoint", BACK_XYZ)
    if kind == "gimbal":
        _as_joint_type(model, "back", "GimbalJoint", BACK_XYZ)
    if kind in ("free", "all"):
        _as_joint_type(model, "ground_pelvis", "FreeJoint", PELVIS_XYZ)
    if kind == "planar":
        _as_joint_type(model, "ground_pelvis", "PlanarJoint", PELVIS_PLANAR)
    if kind in ("custom_xyz", "custom_back_xyz"):
        _rotations_xyz(model, "back", BACK_XYZ)
    if kind in ("custom_xyz", "custom_pelvis_xyz"):
        _rotations_xyz(model, "ground_pelvis", PELVIS_XYZ)
    if kind not in VARIANTS:
        raise ValueError(kind)
    model.set("name", f"subject01_{kind}")
    out.parent.mkdir(parents=True, exist_ok=True)
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    return out
