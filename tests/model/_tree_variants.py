"""OpenSim models made from the Gait2392 subject01 model by XML edits that OpenSim 4.6 reads as the
same model (the red team's F10/F11 cases):

- ``knee_before_hip``: the JointSet with ``knee_l`` and ``hip_l`` exchanged (a child's joint listed
  before its parent's).
- ``back_first``: the ``back`` joint listed first, before ``ground_pelvis``.
- ``reversed``: the whole JointSet listed in reverse.
- ``platform_first``: a 200 kg body ``platform`` welded to ground 0.05 m below its origin, its
  WeldJoint listed first (a force platform or treadmill in the model).
- ``body_frames``: frames owned by bodies (``<Body><components><PhysicalOffsetFrame>``, parent
  ``..``): ankle_l's offset frame on the tibia (0.425 m below its origin) as
  ``/bodyset/tibia_l/ankle_in_tibia`` (absolute path), knee_l's tibia frame as
  ``../../bodyset/tibia_l/knee_in_tibia`` (relative to the joint).
- ``chained``: knee_l's tibia frame parented to ankle_l's tibia frame by absolute path
  (``/jointset/ankle_l/tibia_l_offset``, 0.425 m below the tibia's origin) with the opposite
  translation; knee_l's femur frame parented to hip_l's femur frame by a relative path
  (``../../hip_l/femur_l_offset``). Each frame has the name of the one it is parented to, so a
  path taken by its last name resolves to the frame itself.
- ``all``: every edit above in one model.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
GAIT2392 = ROOT / "datasets" / "gait2392"
MODEL = GAIT2392 / "subject01_gait2392.osim"
VARIANTS = ("knee_before_hip", "back_first", "reversed", "platform_first", "body_frames", "chained", "all")


def _joints(model):
    return model.find("JointSet/objects")


def _joint(model, name: str):
    return next(j for j in _joints(model) if j.get("name") == name)


def _frame(joint, name: str):
    return next(f for f in joint.iter("PhysicalOffsetFrame") if f.get("name") == name)


def _body(model, name: str):
    return next(b for b in model.find("BodySet/objects") if b.get("name") == name)


def _knee_before_hip(model) -> None:
    joints = _joints(model)
    items = list(joints)
    i, k = (next(n for n, j in enumerate(items) if j.get("name") == name) for name in ("hip_l", "knee_l"))
    items[i], items[k] = items[k], items[i]
    _relist(joints, items)


def _back_first(model) -> None:
    joints = _joints(model)
    items = list(joints)
    back = next(j for j in items if j.get("name") == "back")
    _relist(joints, [back] + [j for j in items if j is not back])


def _reversed(model) -> None:
    joints = _joints(model)
    _relist(joints, list(joints)[::-1])


def _relist(holder, items) -> None:
    for item in list(holder):
        holder.remove(item)
    holder.extend(items)


def _platform_first(model) -> None:
    body = ET.Element("Body", name="platform")
    ET.SubElement(body, "mass").text = "200"
    ET.SubElement(body, "mass_center").text = "0 0 0"
    ET.SubElement(body, "inertia").text = "10 10 10 0 0 0"
    model.find("BodySet/objects").append(body)
    weld = ET.Element("WeldJoint", name="ground_platform")
    ET.SubElement(weld, "socket_parent_frame").text = "ground_offset"
    ET.SubElement(weld, "socket_child_frame").text = "platform_offset"
    frames = ET.SubElement(weld, "frames")
    for name, parent, translation in (("ground_offset", "/ground", "0 -0.05 0"), ("platform_offset", "/bodyset/platform", "0 0 0")):
        frame = ET.SubElement(frames, "PhysicalOffsetFrame", name=name)
        ET.SubElement(frame, "socket_parent").text = parent
        ET.SubElement(frame, "translation").text = translation
        ET.SubElement(frame, "orientation").text = "0 0 0"
    _joints(model).insert(0, weld)


def _move_to_body(model, joint: str, frame_name: str, body: str, new_name: str, socket: str, path: str) -> None:
    """Move ``joint``'s offset frame ``frame_name`` into ``body``'s components as ``new_name``
    (parent '..', the body), the joint's ``socket`` naming it by ``path``."""
    j = _joint(model, joint)
    frame = _frame(j, frame_name)
    j.find("frames").remove(frame)
    frame.set("name", new_name)
    frame.find("socket_parent").text = ".."
    b = _body(model, body)
    components = b.find("components")
    if components is None:
        components = ET.Element("components")
        b.insert(0, components)
    components.append(frame)
    j.find(socket).text = path


def _body_frames(model) -> None:
    _move_to_body(model, "ankle_l", "tibia_l_offset", "tibia_l", "ankle_in_tibia", "socket_parent_frame",
                  "/bodyset/tibia_l/ankle_in_tibia")
    _move_to_body(model, "knee_l", "tibia_l_offset", "tibia_l", "knee_in_tibia", "socket_child_frame",
                  "../../bodyset/tibia_l/knee_in_tibia")


def _chained(model, ankle_frame_path: str = "/jointset/ankle_l/tibia_l_offset") -> None:
    ankle_y = _ankle_y(model)
    knee = _joint(model, "knee_l")
    tibia = _frame(knee, "tibia_l_offset")
    assert tibia.findtext("translation").split() == ["0", "0", "0"] and float(ankle_y) < -0.4
    tibia.find("socket_parent").text = ankle_frame_path
    tibia.find("translation").text = f"0 {ankle_y.lstrip('-')} 0"
    _frame(knee, "femur_l_offset").find("socket_parent").text = "../../hip_l/femur_l_offset"


def _ankle_y(model) -> str:
    return next(f for f in model.iter("PhysicalOffsetFrame") if f.get("name") in ("tibia_l_offset", "ankle_in_tibia")
                and f.findtext("translation").split()[1] != "0").findtext("translation").split()[1]


def _all(model) -> None:
    """Every edit: the ankle's tibia frame owned by the tibia, knee_l's tibia frame chained to it."""
    _move_to_body(model, "ankle_l", "tibia_l_offset", "tibia_l", "ankle_in_tibia", "socket_parent_frame",
                  "/bodyset/tibia_l/ankle_in_tibia")
    _chained(model, "/bodyset/tibia_l/ankle_in_tibia")
    for edit in (_knee_before_hip, _back_first, _platform_first):
        edit(model)


_EDITS = {"knee_before_hip": [_knee_before_hip], "back_first": [_back_first], "reversed": [_reversed],
          "platform_first": [_platform_first], "body_frames": [_body_frames], "chained": [_chained]}
_EDITS["all"] = [_all]


def write_variant(kind: str, folder: Path) -> Path:
    """Write the ``kind`` variant of the Gait2392 model to ``folder/<kind>.osim``."""
    tree = ET.parse(MODEL)
    model = tree.getroot().find("Model")
    for edit in _EDITS[kind]:
        edit(model)
    out = Path(folder) / f"{kind}.osim"
    tree.write(out, encoding="utf-8", xml_declaration=True)
    return out


def copy_trial(folder: Path) -> Path:
    """The Gait2392 walk (IK, GRF .mot and ExternalLoads .xml) copied into ``folder``."""
    import shutil

    for name in ("subject01_walk1_ik.mot", "subject01_walk1_grf.mot", "subject01_walk1_grf.xml"):
        shutil.copy(GAIT2392 / name, Path(folder) / name)
    return Path(folder)

