"""The visual geometry a page draws, read from the URDF without loading a mesh.

``pin.buildGeomFromUrdf(..., VISUAL)`` loads every mesh file into a coal BVH (0.5 s for the
shipped Gait2354 model), which the playback never uses: it draws each mesh from its file
(:func:`pipeline.playback.meshes.display_mesh`, cached per process). :func:`visual_geometry`
builds the same GeometryModel — names ``<link>_<i>``, parent joint and frame, placement,
mesh path and scale, colour — from the URDF's ``<visual>`` elements, with a placeholder shape
for a mesh and the coal shape for a box, cylinder or sphere. A URDF it does not understand
(another geometry, a texture) is handed to Pinocchio's own parser.
Display only: nothing physical is computed from this model.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

DEFAULT_RGBA = (0.9, 0.9, 0.9, 1.0)  # Pinocchio's colour of a visual without a material


class _Unsupported(Exception):
    """A visual this reader does not build the way Pinocchio would."""


def _floats(text: str | None, default) -> np.ndarray:
    return np.array([float(v) for v in text.split()], dtype=float) if text else np.array(default, dtype=float)


def _origin(visual) -> pin.SE3:
    """The ``<origin xyz rpy>`` of a URDF element (roll-pitch-yaw about fixed X, Y, Z)."""
    origin = visual.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, (0.0, 0.0, 0.0))
    rpy = _floats(origin.get("rpy") if origin is not None else None, (0.0, 0.0, 0.0))
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _shape(visual, urdf: Path, package_dirs):
    """(coal shape, mesh path, mesh scale) of a ``<visual>``'s geometry."""
    import coal

    from pipeline.model.loader import _mesh_path

    geometry = visual.find("geometry")
    element = next(iter(geometry), None) if geometry is not None else None
    if element is None:
        raise _Unsupported("a visual without geometry")
    if element.tag == "mesh":
        path = _mesh_path(element.get("filename", ""), urdf, [Path(p) for p in package_dirs])
        return coal.Sphere(0.0), str(path), _floats(element.get("scale"), (1.0, 1.0, 1.0))
    if element.tag == "box":
        return coal.Box(*_floats(element.get("size"), ())), "BOX", np.ones(3)
    if element.tag == "cylinder":
        return coal.Cylinder(float(element.get("radius")), float(element.get("length"))), "CYLINDER", np.ones(3)
    if element.tag == "sphere":
        return coal.Sphere(float(element.get("radius"))), "SPHERE", np.ones(3)
    raise _Unsupported(f"a <{element.tag}> visual")


def _colour(visual, materials: dict) -> tuple[bool, np.ndarray]:
    """(override material, RGBA) of a ``<visual>``: its material's colour, else Pinocchio's grey."""
    material = visual.find("material")
    if material is None:
        return False, np.array(DEFAULT_RGBA)
    if material.find("texture") is not None:
        raise _Unsupported("a textured material")
    colour = material.find("color")
    rgba = colour.get("rgba") if colour is not None else materials.get(material.get("name"))
    if rgba is None:
        raise _Unsupported("a material without a colour")
    return True, _floats(rgba, DEFAULT_RGBA)


def _links_in_tree_order(root) -> list:
    """The links as Pinocchio's URDF reader visits them: depth first from the root, each link's children
    in the order of their joints' names (urdfdom keeps the joints in a map sorted by name)."""
    links = {link.get("name"): link for link in root.findall("link")}
    children: dict[str, list[str]] = {}
    has_parent = set()
    joints = sorted(root.findall("joint"), key=lambda joint: joint.get("name").encode("utf-8"))
    for joint in joints:
        parent, child = joint.find("parent").get("link"), joint.find("child").get("link")
        children.setdefault(parent, []).append(child)
        has_parent.add(child)
    roots = [name for name in links if name not in has_parent]
    order, stack = [], list(reversed(roots))
    while stack:
        name = stack.pop()
        order.append(links[name])
        stack.extend(reversed(children.get(name, [])))
    return order


def visual_geometry(model: pin.Model, urdf: str | Path, package_dirs) -> pin.GeometryModel:
    """The URDF's visual GeometryModel for ``model`` (built from that URDF), meshes not loaded.

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> km = load_model("subject01", geometry=False)
    >>> geometry = visual_geometry(km.model, km.urdf_path, [km.urdf_path.parent.parent, km.urdf_path.parent])
    >>> geometry.geometryObjects[0].name, Path(geometry.geometryObjects[0].meshPath).name
    ('pelvis_0', 'sacrum.stl')
    """
    urdf = Path(urdf)
    try:
        return _read(model, urdf, package_dirs)
    except (_Unsupported, AttributeError, TypeError, ValueError):  # Pinocchio's parser says it its way
        dirs = [str(p) for p in package_dirs]
        return pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL, package_dirs=dirs)


def _read(model: pin.Model, urdf: Path, package_dirs) -> pin.GeometryModel:
    root = ET.parse(urdf).getroot()
    materials = {m.get("name"): m.find("color").get("rgba") for m in root.findall("material") if m.find("color") is not None}
    geometry_model = pin.GeometryModel()
    for link in _links_in_tree_order(root):
        visuals = link.findall("visual")
        if not visuals:
            continue
        frame_id = model.getFrameId(link.get("name"), pin.FrameType.BODY)
        if frame_id >= model.nframes:
            raise _Unsupported(f"no body frame for link {link.get('name')!r}")
        frame = model.frames[frame_id]
        for index, visual in enumerate(visuals):
            shape, path, scale = _shape(visual, urdf, package_dirs)
            override, rgba = _colour(visual, materials)
            geometry_model.addGeometryObject(pin.GeometryObject(
                f"{link.get('name')}_{index}", frame.parentJoint, frame_id, frame.placement * _origin(visual), shape,
                path, scale, override, rgba))
    return geometry_model


def display_model(name_or_path, side: str | None = None):
    """The braced model (:func:`pipeline.model.load_model`, no collision geometry) with the visual
    geometry of :func:`visual_geometry` and the brace's display shapes: what a page draws."""
    from pipeline.model import load_model
    from pipeline.model.brace import brace_visuals

    km = load_model(name_or_path, brace=True, geometry=False, side=side)
    if getattr(km, "visual_model", None) is None:  # (a model that comes with its visual geometry keeps it)
        urdf = Path(km.urdf_path)
        km.visual_model = visual_geometry(km.model, urdf, [urdf.parent.parent, urdf.parent])
        for visual in brace_visuals(km):
            km.visual_model.addGeometryObject(visual)
    return km
