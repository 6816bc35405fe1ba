"""The meshcat scene of a trial: meshes on their bodies, force arrows, a floor, the animation.

:func:`animate` loads a model's visual geometry into a meshcat scene and adds a meshcat
**Animation** resampled at ``fps`` frames per second, the display rate (play / pause /
reset, speed and a time scrubber under *Open Controls → Animations*). Without ``vis`` the
scene is recorded in this process (:func:`offline_visualizer`: no server, no socket).

Scene tree (under ``/meshcat/unloader``)::

    bodies/<joint>/<geometry>    each mesh, fixed on its joint's frame; only bodies move
    arrows/<name>/{shaft,head}   a force (or torque) arrow: root pose, shaft and head scale
    floor                        a thin slab at ground height (y = 0) under the walk

Frames. The scene is in the model's world frame, OpenSim ground (Y up, X forward, Z to the
subject's right), SI units. Meshcat's world is Z up, so everything hangs under one node
``/meshcat/unloader`` rotated +90° about X (OpenSim Y → meshcat Z). Meshcat's camera
orbits meshcat's origin, so that node, the floor grid and the axes are shifted together to
put the centre of the model's box over the trial there (the floor stays at ground y = 0);
the camera looks from the subject's front-right, slightly above.

Arrows. A force F (N) applied at a point p (m) is drawn from p along F, ``|F| · scale`` long
(default :data:`FORCE_SCALE` = 1 mm per N: a 700 N ground reaction is 0.70 m), as a
cylinder shaft and a cone head of :data:`HEAD_LENGTH`; an arrow shorter than two head
lengths has its head shrunk to half its length. An arrow whose ``|F|`` is below
:data:`FORCE_EPS`, or not finite, is hidden in that frame (three.js ``visible`` track),
keeping its last direction.

Size. The animation is sent as three.js keyframe tracks (``times``/``values``) of float32
arrays, one position and one quaternion track per moving body, and keys inside a run of
equal values are dropped (exact for three.js's linear and discrete interpolation): a
10,000-frame trial at 100 Hz (100 s, 3,001 frames at 30 fps) stays a few MB
(``benchmarks/bench_page.py``).
"""

from __future__ import annotations

import functools
import logging
import re
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import umsgpack



class _NotebookHTML:
    """``IPython.display.HTML``, imported when first called (meshcat's notebook cells)."""

    def __new__(cls, *args, **kwargs):
        from IPython.display import HTML

        return HTML(*args, **kwargs)


def _import_meshcat():
    """meshcat, without loading IPython for it.

    ``meshcat.visualizer`` imports ``IPython.display.HTML`` at import time, for its notebook
    helpers (``jupyter_cell``, ``render_static``) only: IPython's import is half of meshcat's and
    a tenth of a second of every report page. Unless IPython is loaded already, meshcat is
    imported with a placeholder for it — :class:`_NotebookHTML`, which imports the real one when
    a notebook helper is used — and the placeholder is removed at once, so an ``import IPython``
    afterwards gets the real package (``tests/results/test_playback.py``).
    """
    import sys
    import types

    placeholders = {}
    if "IPython" not in sys.modules:
        package, display = types.ModuleType("IPython"), types.ModuleType("IPython.display")
        display.HTML = _NotebookHTML
        package.display = display
        placeholders = {"IPython": package, "IPython.display": display}
        sys.modules.update(placeholders)
    try:
        with warnings.catch_warnings():  # meshcat imports pyzmq's deprecated zmq.eventloop.ioloop
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat
            import meshcat.geometry
    finally:
        for name, module in placeholders.items():
            if sys.modules.get(name) is module:
                del sys.modules[name]
    return meshcat


meshcat = _import_meshcat()
mg = meshcat.geometry

from pipeline.playback.meshes import MAX_FACES, display_mesh

log = logging.getLogger("unloader.playback")

ROOT = "unloader"  # meshcat node holding the whole scene, /meshcat/unloader
FORCE_SCALE = 1e-3  # m of arrow per N of force (1 mm per N)
KNEE_FORCE_SCALE = 1e-4  # knee contact forces (2–3 kN): 0.1 mm per N, 0.2 m for 2 kN
TORQUE_SCALE = 1e-2  # m of arrow per N·m of brace torque (20 N·m: 0.2 m)
FORCE_EPS = 1.0  # N (or N·m): a smaller load is not drawn
HEAD_LENGTH = 0.04  # m, cone head of an arrow
HEAD_RADIUS = 0.02  # m
SHAFT_RADIUS = 0.008  # m
HIDDEN_SCALE = 1e-6  # shaft length factor of a hidden arrow (never exactly 0 for three.js)
ARROW_COLORS = (0xE8590C, 0x1C7ED6, 0x2F9E44, 0xAE3EC9, 0xF59F00)  # medial, lateral, ...
FLOOR_COLOR = 0xB8B8B0
FLOOR_MARGIN = 0.5  # m of floor around the trial's box

# OpenSim ground (Y up) -> meshcat world (Z up): +90 degrees about X.
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


@dataclass(frozen=True)
class ArrowStyle:
    """How one arrow is drawn: colour 0xRRGGBB, opacity 0–1, length per unit of load (m/N or m/(N·m));
    None = the ``force_scale`` given to :func:`animate`."""

    color: int = ARROW_COLORS[0]
    opacity: float = 1.0
    scale: float | None = None
    radius_factor: float = 1.0  # shaft and head radius relative to SHAFT_RADIUS, HEAD_RADIUS


# --------------------------------------------------------------------------- time


def frame_times(time: np.ndarray, fps: float) -> np.ndarray:
    """Animation frame times (s): from ``time[0]`` every ``1/fps`` s, not past ``time[-1]``.

    There are ``floor(duration · fps) + 1`` frames (duration · fps + 1 when that is whole).

    Example
    -------
    >>> frame_times(np.array([0.5, 1.5, 2.5]), fps=30).shape
    (61,)
    """
    time = np.asarray(time, dtype=float)
    if fps <= 0:
        raise ValueError(f"fps must be positive, not {fps}")
    duration = float(time[-1] - time[0])
    count = int(np.floor(duration * fps + 1e-9)) + 1
    return time[0] + np.arange(count) / fps


def _bracket(time: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index i and fraction alpha in [0, 1] with t = time[i] + alpha · (time[i+1] - time[i])."""
    i = np.clip(np.searchsorted(time, t, side="right") - 1, 0, len(time) - 2)
    alpha = np.clip((t - time[i]) / (time[i + 1] - time[i]), 0.0, 1.0)
    return i, alpha


def resample_configurations(model: pin.Model, time: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Configurations (len(t), nq) at times ``t`` (s), interpolated on the model's manifold.

    ``pin.interpolate`` between the bracketing samples: linear for revolute and prismatic
    coordinates, geodesic for free-flyer and spherical joints. Times outside ``time`` take
    the end sample.

    Example
    -------
    >>> model = pin.buildSampleModelManipulator()
    >>> q = np.array([np.zeros(model.nq), np.ones(model.nq)])
    >>> float(resample_configurations(model, np.array([0.0, 2.0]), q, np.array([0.5]))[0, 0])
    0.25
    """
    time, q = check_trajectory(model, time, q)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if len(time) == 1:
        return np.repeat(q, len(t), axis=0)
    index, alpha = _bracket(time, t)
    if model.nq == model.nv and all(j.nq == 1 for j in model.joints[1:]):  # all 1-DOF joints: linear is exact
        return q[index] + alpha[:, None] * (q[index + 1] - q[index])
    return np.array([pin.interpolate(model, q[i], q[i + 1], a) for i, a in zip(index, alpha)])


def resample_vectors(time: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of (N, 3) ``values`` sampled at ``time`` onto times ``t``.

    Example
    -------
    >>> resample_vectors(np.array([0.0, 1.0]), np.array([[0, 0, 0], [2, 4, 6.0]]), np.array([0.5]))
    array([[1., 2., 3.]])
    """
    values = np.asarray(values, dtype=float)
    return np.column_stack([np.interp(t, time, values[:, k]) for k in range(values.shape[1])])


def check_trajectory(model: pin.Model, time, q) -> tuple[np.ndarray, np.ndarray]:
    """(time, q) as float arrays; ValueError unless q is (len(time), nq) and time increases."""
    time = np.asarray(time, dtype=float).ravel()
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape != (len(time), model.nq):
        raise ValueError(f"q must be (len(time), nq) = ({len(time)}, {model.nq}), not {q.shape}")
    if len(time) == 0 or (len(time) > 1 and np.any(np.diff(time) <= 0)):
        raise ValueError("time must be non-empty and strictly increasing")
    return time, q


# --------------------------------------------------------------------------- arrows


def arrow_length(force: np.ndarray, scale: float = FORCE_SCALE) -> np.ndarray:
    """Drawn arrow length (m) of forces (..., 3) N: ``|F| · scale``, 0 below FORCE_EPS or NaN.

    Example
    -------
    >>> float(arrow_length(np.array([0.0, 300.0, 400.0])))  # 500 N at 1 mm/N
    0.5
    """
    magnitude = np.linalg.norm(np.asarray(force, dtype=float), axis=-1)
    magnitude = np.where(np.isfinite(magnitude) & (magnitude >= FORCE_EPS), magnitude, 0.0)
    return magnitude * scale


def rotation_y_to(direction: np.ndarray) -> np.ndarray:
    """The 3×3 rotation taking +Y onto the unit vector along ``direction`` (shortest arc).

    Example
    -------
    >>> bool(np.allclose(rotation_y_to(np.array([1.0, 0, 0])) @ [0, 1, 0], [1, 0, 0]))
    True
    """
    x, y, z, w = quaternions_y_to(np.asarray(direction, dtype=float)[None, :])[0]
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def quaternions_y_to(directions: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w; three.js order) taking +Y onto each row of ``directions``.

    Shortest arc: q ∝ (Y × u, 1 + Y·u); for u = −Y, π about X.

    Example
    -------
    >>> (quaternions_y_to(np.array([[0.0, 2.0, 0.0], [0.0, -1.0, 0.0]])).round(6) + 0.0).tolist()
    [[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]]
    """
    u = np.asarray(directions, dtype=float)
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    q = np.column_stack([u[:, 2], np.zeros(len(u)), -u[:, 0], 1.0 + u[:, 1]])
    opposite = q[:, 3] < 1e-9
    q[opposite] = [1.0, 0.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def arrow_parts(length: float) -> tuple[float, float]:
    """(shaft length m, head scale) of an arrow ``length`` m long from tail to tip.

    The head is HEAD_LENGTH long, shrunk to ``length / 2`` for short arrows.

    Example
    -------
    >>> arrow_parts(0.5)
    (0.46, 1.0)
    >>> arrow_parts(0.04)
    (0.02, 0.5)
    """
    head_scale = min(1.0, length / (2 * HEAD_LENGTH))
    return round(length - head_scale * HEAD_LENGTH, 15), head_scale


def arrow_tracks(points: np.ndarray, forces: np.ndarray, scale: float) -> dict[str, np.ndarray]:
    """Per-frame values of one arrow: root position (N, 3) and quaternion (N, 4), visible (N,),
    shaft scale (N, 3) = (1, shaft length, 1), head position (N, 3) = (0, shaft length, 0) and
    head scale (N, 3). A hidden frame keeps the last shown direction (+Y before any)."""
    points, forces = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
    length = arrow_length(forces, scale)
    visible = length > 0
    n = len(length)
    quaternion = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    if visible.any():
        quaternion[visible] = quaternions_y_to(forces[visible])
        last = np.maximum.accumulate(np.where(visible, np.arange(n), -1))  # last shown frame, -1 = none
        quaternion = np.where((last >= 0)[:, None], quaternion[np.maximum(last, 0)], quaternion)
    head = np.minimum(1.0, length / (2 * HEAD_LENGTH))
    shaft = np.round(length - head * HEAD_LENGTH, 15)
    shaft = np.where(visible, np.maximum(shaft, HIDDEN_SCALE), HIDDEN_SCALE)
    head = np.where(visible, head, HIDDEN_SCALE)
    zeros, ones = np.zeros(n), np.ones(n)
    return {
        "position": np.where(np.isfinite(points).all(axis=1)[:, None], points, 0.0),
        "quaternion": quaternion,
        "visible": visible,
        "shaft_scale": np.column_stack([ones, shaft, ones]),
        "head_position": np.column_stack([zeros, shaft, zeros]),
        "head_scale": np.column_stack([head, head, head]),
    }


@functools.lru_cache(maxsize=16)
def _arrow_meshes(radius_factor: float) -> tuple[mg.TriangularMeshGeometry, mg.TriangularMeshGeometry]:
    """Unit shaft (y from 0 to 1) and head (base at y = 0, tip at HEAD_LENGTH), along +Y."""
    import trimesh

    turn = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])  # trimesh's +Z axis -> +Y
    shaft = trimesh.creation.cylinder(radius=SHAFT_RADIUS * radius_factor, height=1.0, sections=16)
    shaft.apply_translation([0, 0, 0.5]).apply_transform(turn)
    head = trimesh.creation.cone(radius=HEAD_RADIUS * radius_factor, height=HEAD_LENGTH, sections=16)
    head.apply_transform(turn)
    return CompactMesh(shaft.vertices, shaft.faces), CompactMesh(head.vertices, head.faces)


def _add_arrow_objects(vis: meshcat.Visualizer, name: str, style: ArrowStyle) -> None:
    material = mg.MeshPhongMaterial(color=style.color, opacity=style.opacity, transparent=style.opacity < 1.0)
    shaft, head = _arrow_meshes(style.radius_factor)
    node = vis[f"{ROOT}/arrows/{name}"]
    node["shaft"].set_object(shaft, material)
    node["head"].set_object(head, material)


def check_arrows(arrows: Mapping | None, n: int) -> dict:
    """{node name: (points (n, 3), forces (n, 3))}; ValueError on a wrong shape."""
    checked = {}
    for name, (points, forces) in (arrows or {}).items():
        points, forces = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
        if points.shape != (n, 3) or forces.shape != (n, 3):
            raise ValueError(f"arrow {name!r}: points and forces must be ({n}, 3), not {points.shape}, {forces.shape}")
        checked[node_name(name)] = (points, forces)
    return checked


# --------------------------------------------------------------------------- meshes in the scene


class CompactMesh(mg.TriangularMeshGeometry):
    """A triangle mesh sent with 16-bit indices when it has fewer than 65,536 vertices."""

    def lower(self, object_data):
        lowered = super().lower(object_data)
        if len(self.vertices) < 65536:  # row-major triangles, as meshcat packs its Uint32 ones
            index = umsgpack.Ext(0x14, np.ascontiguousarray(self.faces, dtype=np.uint16).tobytes())
            lowered["data"]["index"].update(type="Uint16Array", array=index)
        return lowered


def node_name(name: str) -> str:
    """A meshcat-safe node name (letters, digits, ``_.-``)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name)


def _color(rgba) -> tuple[int, float]:
    rgba = np.clip(np.asarray(rgba, dtype=float), 0.0, 1.0)
    r, g, b = (int(round(c * 255)) for c in rgba[:3])
    return (r << 16) + (g << 8) + b, float(rgba[3]) if len(rgba) > 3 else 1.0


def body_node(model: pin.Model, joint: int) -> str:
    """The scene node (relative to /meshcat/unloader) of a joint's body: ``bodies/<joint name>``."""
    return f"bodies/{node_name(model.names[joint])}"


def load_geometry(
    vis: meshcat.Visualizer, model: pin.Model, visual_model: pin.GeometryModel, *, max_faces: int = MAX_FACES
) -> dict[int, np.ndarray]:
    """Send every displayable geometry of ``visual_model`` to ``vis``, decimated, on its body.

    Each geometry becomes ``bodies/<joint>/<name>``, a Phong mesh in its ``meshColor``, at
    its fixed placement in the joint frame; one that cannot be displayed is logged and
    skipped. Returns geometry index -> its mesh's bounds (2, 3) m in the geometry frame.
    """
    shown = {}
    for index, geometry in enumerate(visual_model.geometryObjects):
        mesh = display_mesh(geometry, max_faces)
        if mesh is None or len(mesh.vertices) == 0 or len(mesh.faces) == 0:
            log.warning("geometry %r has no displayable shape; skipped", geometry.name)
            continue
        color, opacity = _color(geometry.meshColor)
        material = mg.MeshPhongMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)
        node = vis[f"{ROOT}/{body_node(model, geometry.parentJoint)}/{node_name(geometry.name)}"]
        node.set_object(CompactMesh(mesh.vertices, mesh.faces), material)
        node.set_transform(geometry.placement.homogeneous)
        shown[index] = np.asarray(mesh.bounds)
    return shown


def scene_bounds(model, visual_model, q: np.ndarray, shown: Mapping[int, np.ndarray]) -> np.ndarray:
    """(2, 3) world box (m) holding the shown geometries' boxes at every configuration in ``q``."""
    data, geometry_data = model.createData(), visual_model.createData()
    corners = {i: np.array(np.meshgrid(*bounds.T)).reshape(3, -1) for i, bounds in shown.items()}  # 8 each
    points = []
    for qk in np.atleast_2d(q):
        pin.forwardKinematics(model, data, qk)
        pin.updateGeometryPlacements(model, data, visual_model, geometry_data)
        points += [geometry_data.oMg[i].rotation @ c + geometry_data.oMg[i].translation[:, None] for i, c in corners.items()]
    points = np.hstack(points).T if points else np.zeros((1, 3))
    return np.array([points.min(axis=0), points.max(axis=0)])


def add_floor(vis: meshcat.Visualizer, bounds: np.ndarray) -> None:
    """A 1 cm slab whose top is ground (y = 0), under the box ``bounds`` plus FLOOR_MARGIN."""
    low, high = bounds[0] - FLOOR_MARGIN, bounds[1] + FLOOR_MARGIN
    size = [high[0] - low[0], 0.01, high[2] - low[2]]
    pose = np.eye(4)
    pose[:3, 3] = [(low[0] + high[0]) / 2, -0.005, (low[2] + high[2]) / 2]
    node = vis[f"{ROOT}/floor"]
    node.set_object(mg.Box(size), mg.MeshLambertMaterial(color=FLOOR_COLOR, opacity=0.9, transparent=True))
    node.set_transform(pose)


def frame_view(vis: meshcat.Visualizer, bounds: np.ndarray) -> None:
    """Centre the view on the world box ``bounds`` (2, 3) m, seen from the front-right, above.

    Meshcat's orbit camera always looks at meshcat's origin, so the scene (and the floor
    grid and axes with it) is shifted to put the box centre there.
    """
    center, size = bounds.mean(axis=0), max(float(np.linalg.norm(np.ptp(bounds, axis=0))), 0.3)
    shift = np.eye(4)
    shift[:3, 3] = -(Y_UP_TO_Z_UP[:3, :3] @ center)
    vis[ROOT].set_transform(shift @ Y_UP_TO_Z_UP)
    vis["/Grid"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    vis["/Grid"].set_property("visible", False)  # the scene has its own floor at ground height
    vis["/Axes"].set_property("visible", False)
    # The camera's own node is Y up, so its offset is written in OpenSim axes: front, up, right.
    offset = 1.1 * size * np.array([0.45, 0.25, 0.86])
    vis["/Cameras/default/rotated/<object>"].set_property("position", offset.tolist())


# --------------------------------------------------------------------------- animation


class KeyframeAnimation:
    """A meshcat animation as three.js keyframe tracks of typed arrays (see module docstring).

    ``clips`` maps a node path (relative to /meshcat/unloader) to {property: values}, values
    (n_frames, k) floats or (n_frames,) booleans at frames 0, 1, … of ``fps``.
    """

    TYPES = {"position": "vector3", "scale": "vector3", "quaternion": "quaternion", "visible": "boolean"}

    def __init__(self, fps: float):
        self.fps = float(fps)
        self.clips: dict[str, dict[str, np.ndarray]] = {}

    def add(self, node: str, prop: str, values: np.ndarray) -> None:
        self.clips.setdefault(node, {})[prop] = np.asarray(values)

    def lower(self) -> list[dict]:
        """The ``animations`` list of meshcat's ``set_animation`` command."""
        return [
            {"path": f"/meshcat/{ROOT}/{node}", "clip": {
                "fps": self.fps, "name": "default",
                "tracks": [_lower_track(prop, self.TYPES[prop], values) for prop, values in tracks.items()],
            }}
            for node, tracks in self.clips.items()
        ]

    @property
    def track_count(self) -> int:
        return sum(len(t) for t in self.clips.values())


def kept_keys(values: np.ndarray, discrete: bool = False) -> np.ndarray:
    """Indices of the keyframes to keep: first, last, and each frame whose value differs from
    the previous (discrete) or from either neighbour (linear); the rest lie inside a run of
    equal values and interpolate to the same value.

    Example
    -------
    >>> kept_keys(np.array([0.0, 0, 0, 1, 2, 2, 2])).tolist()
    [0, 2, 3, 4, 6]
    >>> kept_keys(np.array([True, True, False, False]), discrete=True).tolist()
    [0, 2, 3]
    """
    v = values.reshape(len(values), -1)
    if len(v) <= 2:
        return np.arange(len(v))
    changed = np.any(v[1:] != v[:-1], axis=1)  # frame k+1 differs from frame k
    keep = np.ones(len(v), dtype=bool)
    if discrete:
        keep[1:-1] = changed[:-1]
    else:
        keep[1:-1] = changed[:-1] | changed[1:]
    return np.flatnonzero(keep)


def _lower_track(prop: str, jstype: str, values: np.ndarray) -> dict:
    if jstype == "boolean":
        values = np.asarray(values, dtype=bool)
        keep = kept_keys(values, discrete=True)
        return {"name": f".{prop}", "type": jstype, "times": keep.astype(float).tolist(),
                "values": [bool(v) for v in values[keep]]}
    values = np.asarray(values, dtype=np.float32)
    keep = kept_keys(values)
    return {"name": f".{prop}", "type": jstype,
            "times": umsgpack.Ext(0x17, keep.astype(np.float32).tobytes()),
            "values": umsgpack.Ext(0x17, np.ascontiguousarray(values[keep]).tobytes())}


class SetKeyframeAnimation:
    """Meshcat's ``set_animation`` command for a :class:`KeyframeAnimation`."""

    def __init__(self, animation: KeyframeAnimation, play: bool = True, repetitions: float = 1):
        self.animation, self.play, self.repetitions = animation, play, repetitions

    def lower(self) -> dict:
        return {"type": "set_animation", "path": "", "animations": self.animation.lower(),
                "options": {"play": self.play, "repetitions": self.repetitions}}


def body_poses(model: pin.Model, q: np.ndarray, joints: list[int]) -> dict[int, np.ndarray]:
    """{joint: (n_frames, 7) position (m) + quaternion (x, y, z, w)} of each joint frame in world."""
    data = model.createData()
    poses = {j: np.empty((len(q), 7)) for j in joints}
    for frame, qk in enumerate(q):
        pin.forwardKinematics(model, data, qk)
        for j in joints:
            poses[j][frame] = pin.SE3ToXYZQUAT(data.oMi[j])
    return poses


def build_animation(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    q: np.ndarray,
    *,
    shown: Mapping[int, np.ndarray],
    arrows: Mapping | None = None,
    styles: Mapping[str, ArrowStyle] | None = None,
    force_scale: float = FORCE_SCALE,
    fps: float = 30,
) -> KeyframeAnimation:
    """The animation of configurations ``q`` (n_frames, nq) at frames 0, 1, … (``fps``).

    ``arrows`` maps a node name to (points, forces), each (n_frames, 3) in world frame.
    """
    animation = KeyframeAnimation(fps)
    joints = sorted({visual_model.geometryObjects[i].parentJoint for i in shown} - {0})  # 0: the fixed world
    for joint, pose in body_poses(model, q, joints).items():
        animation.add(body_node(model, joint), "position", pose[:, :3])
        animation.add(body_node(model, joint), "quaternion", pose[:, 3:])
    for name, (points, forces) in (arrows or {}).items():
        style = (styles or {}).get(name) or ArrowStyle()
        tracks = arrow_tracks(points, forces, force_scale if style.scale is None else style.scale)
        node = f"arrows/{name}"
        for prop in ("position", "quaternion", "visible"):
            animation.add(node, prop, tracks[prop])
        animation.add(f"{node}/shaft", "scale", tracks["shaft_scale"])
        animation.add(f"{node}/head", "position", tracks["head_position"])
        animation.add(f"{node}/head", "scale", tracks["head_scale"])
    return animation


def animate(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    time: np.ndarray,
    q: np.ndarray,
    *,
    arrows: Mapping | None = None,
    styles: Mapping[str, ArrowStyle] | None = None,
    fps: float = 30,
    vis: meshcat.Visualizer | None = None,
    force_scale: float = FORCE_SCALE,
    max_faces: int = MAX_FACES,
    loop: bool = True,
    floor: bool = True,
    framing: str = "trial",
) -> meshcat.Visualizer:
    """Load the model into meshcat and add its animation; the Visualizer.

    ``time`` (N,) s, strictly increasing; ``q`` (N, nq) the model's configurations;
    ``arrows`` name → (points (N, 3) m, forces (N, 3) N) in world (OpenSim ground) frame,
    drawn ``|F| · scale`` long (``styles[name].scale``, else ``force_scale``, m per N);
    ``styles`` name → :class:`ArrowStyle` (default: ARROW_COLORS in turn). The animation has
    ``floor(duration · fps) + 1`` frames, q resampled with ``pin.interpolate``, arrows
    linearly. ``vis`` None records the scene offline (:func:`offline_visualizer`); pass a
    live Visualizer (see :func:`pipeline.playback.server.serve`) to show it in a browser.
    ``loop`` repeats the animation until paused; ``floor`` adds the ground slab (under the
    whole trial). ``framing``: "trial" points the camera at the box holding the model over
    the whole trial; "start" at the model's box in the first frame (for a page whose camera
    then follows the subject, :func:`pipeline.playback.page.view_controls`).

    Example
    -------
    >>> model = pin.buildSampleModelManipulator()
    >>> visual = pin.buildSampleGeometryModelManipulator(model)
    >>> vis = animate(model, visual, np.array([0.0, 1.0]), np.zeros((2, model.nq)))
    """
    time, q = check_trajectory(model, time, q)
    arrows = check_arrows(arrows, len(time))
    styles = {node_name(k): v for k, v in (styles or {}).items()}
    styles = {name: styles.get(name) or ArrowStyle(color=ARROW_COLORS[i % len(ARROW_COLORS)]) for i, name in enumerate(arrows)}
    vis = offline_visualizer() if vis is None else vis
    t = frame_times(time, fps)
    q_frames = resample_configurations(model, time, q, t)
    arrows_frames = {name: (resample_vectors(time, p, t), resample_vectors(time, f, t)) for name, (p, f) in arrows.items()}

    vis[ROOT].delete()
    shown = load_geometry(vis, model, visual_model, max_faces=max_faces)
    for name in arrows_frames:
        _add_arrow_objects(vis, name, styles[name])
    bounds = scene_bounds(model, visual_model, q_frames[:: max(1, len(t) // 16)], shown)
    if floor:
        add_floor(vis, bounds)
    if framing not in ("trial", "start"):
        raise ValueError(f"framing must be 'trial' or 'start', not {framing!r}")
    frame_view(vis, bounds if framing == "trial" else scene_bounds(model, visual_model, q_frames[:1], shown))
    animation = build_animation(
        model, visual_model, q_frames, shown=shown, arrows=arrows_frames, styles=styles, force_scale=force_scale, fps=fps
    )
    vis.window.send(SetKeyframeAnimation(animation, play=True, repetitions=float("inf") if loop else 1))
    log.info("animation: %d frames at %g fps over %.3f s, %d tracks", len(t), fps, t[-1] - t[0], animation.track_count)
    return vis


# --------------------------------------------------------------------------- offline scene


class OfflineWindow:
    """A meshcat window with no server: keeps the scene tree in this process.

    It runs meshcat's own server code (``ZMQWebSocketBridge.handle_zmq``) on the commands,
    so ``static_html()`` returns exactly the page a live server would.
    """

    web_url = None

    def __init__(self):
        self.tree = zmqserver().SceneTree()
        self.websocket_pool: set = set()
        self.zmq_socket = self  # handle_zmq answers through zmq_socket.send
        self._reply = b""

    def send(self, command) -> None:
        if isinstance(command, bytes):  # handle_zmq's answer
            self._reply = command
            return
        data = command.lower()
        self._handle([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])

    def forward_to_websockets(self, frames) -> None:  # no browser is connected
        pass

    def get_scene(self) -> str:
        self._handle([b"get_scene"])
        return self._reply.decode("utf-8")

    def close(self) -> None:
        pass

    def _handle(self, frames) -> None:
        zmqserver().ZMQWebSocketBridge.handle_zmq(self, frames)


def zmqserver():
    """meshcat.servers.zmqserver, imported without its pyzmq DeprecationWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.servers import zmqserver as module
    return module


def offline_visualizer() -> meshcat.Visualizer:
    """A meshcat Visualizer that records its scene in this process (for ``write_html``).

    Example
    -------
    >>> vis = offline_visualizer()
    >>> vis["box"].set_object(mg.Box([0.1, 0.1, 0.1]))
    >>> "MeshCat.Viewer" in vis.static_html()
    True
    """
    return meshcat.Visualizer(window=OfflineWindow())
