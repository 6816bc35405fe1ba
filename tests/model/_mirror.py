"""Mirror an OpenSim trial across the sagittal plane (z → −z): a right-leg trial becomes a left-leg one.

The mirror image of a subject is a subject whose left leg is the original right leg. What changes:

- Model (:func:`mirror_osim`): every name's ``_r``/``_l`` suffix swapped (bodies, joints,
  coordinates, frames, muscles); every position z negated (``location``, ``translation``,
  ``mass_center``, ...); every orientation (body-fixed X-Y-Z angles a, b, c) → (−a, −b, c), since
  M Rx(a) M = Rx(−a), M Ry(b) M = Ry(−b), M Rz(c) M = Rz(c) with M = diag(1, 1, −1); inertia
  products Ixz, Iyz negated (I → M I M); rotation axes u → −M u (an axial vector), translation
  axes u → M u. On the mid-line joints (no side suffix: ground–pelvis, back) an axis that the
  mirror only reverses is kept, and its coordinate negated instead (values, default, range): so
  the mirrored model keeps OpenSim's usual pelvis/lumbar axes, and pelvis_list, pelvis_rotation,
  pelvis_tz, lumbar_bending, lumbar_rotation change sign. The limbs' axes come out as OpenSim's
  own left-leg axes (e.g. hip_l adduction about −x), so limb coordinates keep their values.
- Coordinates (:func:`mirror_motion`): the r/l columns swapped, the mid-line ones above negated.
- Ground reactions (:func:`mirror_external_loads`): the plates swapped (each ExternalForce moves to
  the other foot), force and point z negated, free torque x and y negated (τ → −M τ).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

_SIDE = re.compile(r"(?<=[A-Za-z0-9])_([rlRL])(?=$|[^A-Za-z0-9])")
_POSITIONS = {"location", "translation", "mass_center", "location_in_parent", "gravity"}
_ORIENTATIONS = {"orientation", "orientation_in_parent"}
_JOINTS = {"CustomJoint", "WeldJoint", "PinJoint", "SliderJoint", "UniversalJoint", "FreeJoint", "BallJoint"}
M = np.diag([1.0, 1.0, -1.0])


def swap_sides(text: str) -> str:
    return _SIDE.sub(lambda m: "_" + {"r": "l", "l": "r", "R": "L", "L": "R"}[m.group(1)], text)


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()])


def _text(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def _has_side(name: str) -> bool:
    return bool(_SIDE.search(name or ""))


def mirror_osim(source: Path, target: Path) -> set[str]:
    """Write the mirrored model; return the coordinates whose values must be negated."""
    tree = ET.parse(source)
    root = tree.getroot()
    negated: set[str] = set()
    axis_parent = {}
    for joint in root.iter():
        if joint.tag not in _JOINTS:
            continue
        for ta in joint.iter("TransformAxis"):
            axis_el = ta.find("axis")
            coords = (ta.findtext("coordinates") or "").split()
            if axis_el is None:
                continue
            u = _floats(axis_el.text)
            rotation = ta.get("name", "").startswith("rotation")
            mirrored = -(M @ u) if rotation else M @ u
            if not _has_side(joint.get("name")) and np.allclose(mirrored, -u) and len(coords) == 1:
                negated.add(coords[0])  # keep the axis, negate the coordinate
                axis_parent[axis_el] = u
            else:
                axis_parent[axis_el] = mirrored
    for el in root.iter():
        if el in axis_parent:
            el.text = _text(axis_parent[el])
        elif el.tag in _POSITIONS and el.text and len(el.text.split()) == 3:
            el.text = _text(M @ _floats(el.text))
        elif el.tag in _ORIENTATIONS and el.text and len(el.text.split()) == 3:
            el.text = _text(_floats(el.text) * [-1.0, -1.0, 1.0])
        elif el.tag == "inertia" and el.text and len(el.text.split()) == 6:
            el.text = _text(_floats(el.text) * [1, 1, 1, 1, -1, -1])
        elif el.tag in ("inertia_xz", "inertia_yz") and el.text:
            el.text = repr(-float(el.text))
    for coord in root.iter("Coordinate"):
        if coord.get("name") in negated:
            default = coord.find("default_value")
            if default is not None:
                default.text = repr(-float(default.text))
            rng = coord.find("range")
            if rng is not None:
                lo, hi = _floats(rng.text)
                rng.text = _text([-hi, -lo])
    for el in root.iter():  # names last: the mid-line test above reads the original names
        if el.text:
            el.text = swap_sides(el.text)
        for key, value in el.attrib.items():
            el.set(key, swap_sides(value))
    tree.write(target, encoding="utf-8", xml_declaration=True)
    return negated


def _read_table(path: Path) -> tuple[list[str], list[str], np.ndarray]:
    lines = Path(path).read_text().splitlines()
    end = next(k for k, line in enumerate(lines) if line.strip().lower() == "endheader")
    labels = lines[end + 1].split("\t") if "\t" in lines[end + 1] else lines[end + 1].split()
    labels = [label.strip() for label in labels]
    data = np.array([[float(v) for v in line.split()] for line in lines[end + 2:] if line.strip()])
    return lines[: end + 1], labels, data


def _write_table(path: Path, header: list[str], labels: list[str], data: np.ndarray) -> None:
    rows = ["\t".join(repr(float(v)) for v in row) for row in data]
    Path(path).write_text("\n".join(header + ["\t".join(labels)] + rows) + "\n")


def mirror_motion(source: Path, target: Path, negated: set[str]) -> None:
    """Coordinates: r/l columns swapped (by name), the mid-line out-of-plane ones negated."""
    header, labels, data = _read_table(source)
    for k, label in enumerate(labels):
        if label in negated:
            data[:, k] = -data[:, k]
    _write_table(target, header, [swap_sides(label) for label in labels], data)


def mirror_external_loads(source_xml: Path, target_xml: Path, target_mot: Path) -> None:
    """ExternalLoads and their GRF .mot: plates swapped, z of force and point and x, y of torque negated."""
    tree = ET.parse(source_xml)
    root = tree.getroot()
    negate = set()
    for force in root.iter("ExternalForce"):
        body = force.find("applied_to_body")
        body.text = swap_sides(body.text.strip())
        fid, pid, tid = ((force.findtext(t) or "").strip() for t in ("force_identifier", "point_identifier", "torque_identifier"))
        negate |= {fid + "z", pid + "z", tid + "x", tid + "y"}
    datafile = root.find(".//datafile")
    source_mot = Path(source_xml).parent / datafile.text.strip()
    datafile.text = Path(target_mot).name
    tree.write(target_xml, encoding="utf-8", xml_declaration=True)
    header, labels, data = _read_table(source_mot)
    for k, label in enumerate(labels):
        if label in negate:
            data[:, k] = -data[:, k]
    _write_table(target_mot, header, labels, data)
