"""Find the knees of an OpenSim model from its structure, and their frames from the joints.

Works on the model sidecar's ``joints`` section (plain data: each joint's type, parent and
child bodies, its frames F (on the parent) and M (on the child), coordinates and transform
axes, as in the .osim), whatever the joints and bodies are called: ``knee_r``,
``walker_knee_l``, a 6-DOF JAM knee, a CustomJoint with spline-coupled axes.

How a knee is found (per side)
    1. The pelvis is the child of the joint from ground whose subtree holds the legs (a platform
       or treadmill welded to ground is not it, wherever listed); the pelvis *segment* is the
       pelvis and every body welded to it. The joints are walked in tree order (parents first,
       :func:`tree_order`), whatever order the .osim lists them in.
    2. Legs: the moving joints from the pelvis segment whose lowest descendant body (at the
       default pose, along −gravity) is well below the pelvis (more than half-way from the
       pelvis to the lowest body below it): the hips. The trunk, arms and head never reach
       that low; the feet are the lowest bodies of a standing model.
    3. Side: from the hip's location in the pelvis (OpenSim: +z points to the subject's right),
       from the name suffix ``_r``/``_l`` when the hip lies within 1 mm of the mid-plane.
    4. The knee is the first joint below the hip on the way to the foot (the lowest body) that
       moves (not a WeldJoint, has coordinates): welded sub-segments such as lenhart2015's
       ``femur_distal_r`` are skipped, and side branches that lead to no foot (patellofemoral
       joints, patellae) are never on that way. Its parent body is the thigh (femur), its child
       the shank (tibia).

The knee frame (:func:`knee_spec`, all in the tibia body frame)
    Reference point: the origin of the joint's child frame M (the knee joint centre on the
    tibia). Axes: M's axes, assigned to the anatomical roles ζ antero-posterior (the adduction
    axis, +anterior), η axial (+proximal), ξ medio-lateral (+ to the subject's right, so lateral
    for a right knee, medial for a left one) by their alignment with the tibia's OpenSim axes
    (x anterior, y proximal, z right), signs chosen accordingly and ζ = η × ξ (right-handed). For
    Gait2354/Gait2392 and JAM the joint frame *is* the tibia frame (identity axes); the walker
    knee's frame is rotated (its x is the flexion axis) and gets permuted axes.
    Flexion coordinate: the coordinate of the joint's rotation best aligned with ξ.
    Frontal DOF: the model's own adduction coordinate (a knee coordinate driving, through
    ±identity, a rotation aligned with ζ within 25°), else an added DOF on the knee joint
    (subject01's ``knee_adduction_r``), else None.
    Contact points: ±d/2 along ξ from the reference point, the lateral one at +ξ·lateral_sign,
    d = 40 mm (intercondylar distance, Lerner et al. 2015).

Overrides: :class:`ModelConfig` (``[model]`` in the run configuration) names the knee joint,
the femur body or the tibia body per side when a model is unusual.

Example
-------
>>> import json
>>> from pipeline.paths import data_dir
>>> sidecar = json.loads((data_dir("models") / "subject01/subject01.sidecar.json").read_text())
>>> knees = find_knees(sidecar)
>>> knees["r"]["joint_name"], knees["l"]["tibia_body"], knees["l"]["lateral_sign"]
('knee_r', 'tibia_l', -1.0)
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.model.coupling import function_from_dict, is_identity, is_negation
from pipeline.model.osim import tree_order_indices
from pipeline.params import param

GROUND = "ground"
INTERCONDYLAR_DISTANCE = 0.040  # m, Lerner et al. 2015 (medial and lateral points ±20 mm)
SIDES = ("r", "l")
_SIDE_WORD = {"r": "right", "l": "left"}


@dataclass(frozen=True)
class ModelConfig:
    """Which joint and bodies make each knee, when the structural search should not decide."""

    knee_joint_r: str = param("", "", "OpenSim joint of the right knee ('' = found from the model's structure)",
                              "design choice: first moving joint below the hip on the way to the foot")
    femur_body_r: str = param("", "", "right thigh body carrying the upper cuff ('' = the knee joint's parent)", "")
    tibia_body_r: str = param("", "", "right shank body of the knee frame ('' = the knee joint's child)", "")
    knee_joint_l: str = param("", "", "OpenSim joint of the left knee ('' = found from the model's structure)", "")
    femur_body_l: str = param("", "", "left thigh body ('' = the knee joint's parent)", "")
    tibia_body_l: str = param("", "", "left shank body ('' = the knee joint's child)", "")

    def overrides(self, side: str) -> dict[str, str]:
        return {key: getattr(self, f"{key}_{side}") for key in ("knee_joint", "femur_body", "tibia_body")}


# -- small rigid-body helpers on the sidecar's joint dictionaries ----------------------------
def _rot(axis, angle: float) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _frame(entry: dict) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(entry["rotation"], float), np.asarray(entry["translation"], float)


def _axis_value(axis: dict, values: dict) -> float:
    function = function_from_dict(axis["function"])
    x = values.get(axis["coordinates"][0], 0.0) if axis["coordinates"] else 0.0
    return float(function.value(x))


def joint_motion(joint: dict, values: dict) -> tuple[np.ndarray, np.ndarray]:
    """X_FM (R, p) of a joint for coordinate values (name → rad/m; missing → 0).

    As the importer builds the joint: translations along their axes in F, then the rotations
    body-fixed in listed order (Simbody's FunctionBased mobilizer).
    """
    p = np.zeros(3)
    R = np.eye(3)
    for axis in joint["axes"]:
        if axis["kind"] == "translation":
            direction = np.asarray(axis["axis"], float)
            p = p + _axis_value(axis, values) * direction / np.linalg.norm(direction)
    for axis in joint["axes"]:
        if axis["kind"] == "rotation":
            R = R @ _rot(axis["axis"], _axis_value(axis, values))
    return R, p


def tree_order(joints: list[dict]) -> list[dict]:
    """The joints with every joint after the joint of its parent body (listed order kept where
    it allows), those not connected to ground left out. The importer writes them so; a sidecar
    written otherwise (an .osim's JointSet out of order) is walked the same."""
    return [joints[k] for k in tree_order_indices([(j["parent"], j["child"]) for j in joints])]


def body_poses(joints: list[dict], values: dict) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pose (R, p) in ground of every body for coordinate values (joints in any order)."""
    poses = {GROUND: (np.eye(3), np.zeros(3))}
    for joint in tree_order(joints):
        Rp, pp = poses[joint["parent"]]
        RF, pF = _frame(joint["parent_frame"])
        Rm, pm = joint_motion(joint, values)
        RM, pM = _frame(joint["child_frame"])
        R = Rp @ RF @ Rm @ RM.T
        p = pp + Rp @ (pF + RF @ pm) - R @ pM
        poses[joint["child"]] = (R, p)
    return poses


def default_values(sidecar: dict) -> dict[str, float]:
    return {c["name"]: float(c["default"]) for c in sidecar["coordinates"]}


def zero_values(sidecar: dict) -> dict[str, float]:
    """Every coordinate at 0: OpenSim's reference pose (standing, facing ground +x), whatever the
    model's default values (a scaled model's default may be a seated or flexed pose)."""
    return {c["name"]: 0.0 for c in sidecar["coordinates"]}


def standing_directions(sidecar: dict, poses: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(up, right) unit vectors in ground for the subject standing at the reference pose
    (:func:`zero_values`): up against the model's gravity; right ground z (OpenSim's convention: the
    subject faces +x at the reference pose, however its body frames are oriented) when it is level,
    else (a model built with z up) the z axis of the largest body tree's root (its pelvis) made level."""
    gravity = np.asarray(sidecar.get("gravity", [0, -9.80665, 0]), float)
    up = -gravity / np.linalg.norm(gravity) if np.linalg.norm(gravity) > 0 else np.array([0.0, 1.0, 0.0])
    right = np.array([0.0, 0.0, 1.0])
    if abs(right @ up) > 0.5:
        poses = body_poses(sidecar["joints"], zero_values(sidecar)) if poses is None else poses
        roots = [j for j in sidecar["joints"] if j["parent"] == GROUND]
        sizes = {j["child"]: _subtree_size(j["child"], sidecar["joints"]) for j in roots}
        if sizes:
            right = poses[max(sizes, key=sizes.get)][0][:, 2]
    right = right - (right @ up) * up
    norm = np.linalg.norm(right)
    return up, (right / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0]))


def _subtree_size(body: str, joints: list[dict]) -> int:
    children = defaultdict(list)
    for joint in joints:
        children[joint["parent"]].append(joint["child"])
    count, stack = 0, [body]
    while stack:
        count += 1
        stack += children[stack.pop()]
    return count


# -- finding the knees -------------------------------------------------------------------
def _legs(sidecar: dict) -> dict[str, list[dict]]:
    """side → the joints from the hip to the foot (lowest body), by the model's structure.

    The pelvis is the child of the joint from ground whose subtree holds the legs (the most, if
    several joints leave ground): a treadmill or force platform welded to ground, listed first or
    not, is not the pelvis."""
    joints = tree_order(sidecar["joints"])
    children = defaultdict(list)
    for joint in joints:
        children[joint["parent"]].append(joint)
    gravity = np.asarray(sidecar.get("gravity", [0, -9.80665, 0]), float)
    up = -gravity / np.linalg.norm(gravity) if np.linalg.norm(gravity) > 0 else np.array([0.0, 1.0, 0.0])
    poses = body_poses(joints, default_values(sidecar))
    height = {b: float(p @ up) for b, (_, p) in poses.items() if b != GROUND}
    standing = body_poses(joints, zero_values(sidecar))
    _, right = standing_directions(sidecar, standing)
    legs: dict[str, list[dict]] = {}
    for root in children[GROUND]:
        found = _legs_below(root, children, height, lambda hip: _side_of_hip(hip, standing, right))
        if len(found) > len(legs):
            legs = found
    return legs


def _legs_below(root: dict, children: dict, height: dict, side_of) -> dict[str, list[dict]]:
    """side → hip-to-foot joints of the subtree of ``root`` (a joint from ground), its child the pelvis."""
    pelvis_segment, stack = set(), [root["child"]]
    while stack:  # the pelvis and every body welded to it
        body = stack.pop()
        pelvis_segment.add(body)
        stack += [j["child"] for j in children[body] if j["type"] == "WeldJoint"]

    def paths(body):  # every path of joints from ``body`` down to a leaf body
        below = children[body]
        if not below:
            return [[]]
        return [[j] + rest for j in below for rest in paths(j["child"])]

    subtree, stack = [], [root["child"]]
    while stack:  # every body below ground through ``root``
        subtree.append(stack.pop())
        stack += [j["child"] for j in children[subtree[-1]]]
    pelvis_height, lowest = height[root["child"]], min(height[b] for b in subtree)
    legs: dict[str, list[dict]] = {}
    for hip in (j for b in pelvis_segment for j in children[b] if j["type"] != "WeldJoint"):
        path = [hip] + min(paths(hip["child"]), key=lambda p: height[p[-1]["child"]] if p else height[hip["child"]])
        foot = path[-1]["child"]
        if height[foot] > pelvis_height - 0.5 * (pelvis_height - lowest):
            continue  # trunk, head, arms
        side = side_of(hip)
        if side in legs:
            raise UnloaderError(f"two legs on the {_SIDE_WORD[side]} side (hips {legs[side][0]['name']!r} and "
                                f"{hip['name']!r}): name the knee in [model] knee_joint_{side}")
        legs[side] = path
    return legs


def _side_of_hip(hip: dict, standing: dict | None = None, right: np.ndarray | None = None) -> str:
    """'r' or 'l': the hip's place to the right or left of its pelvis at the reference pose (``standing``
    poses, ``right`` of :func:`standing_directions`), else along the pelvis frame's z, else its name."""
    if standing is not None and right is not None and hip["child"] in standing and hip["parent"] in standing:
        z = float((standing[hip["child"]][1] - standing[hip["parent"]][1]) @ right)
    else:
        z = float(np.asarray(hip["parent_frame"]["translation"], float)[2])
    if abs(z) > 1e-3:
        return "r" if z > 0 else "l"
    for name in (hip["name"], hip["child"]):
        if name.endswith(("_r", "_R")):
            return "r"
        if name.endswith(("_l", "_L")):
            return "l"
    raise UnloaderError(f"hip {hip['name']!r} lies on the mid-plane and its name says no side: "
                        "name the knees in [model] knee_joint_r / knee_joint_l")


def _moves(joint: dict) -> bool:
    return joint["type"] != "WeldJoint" and bool(joint["coordinates"])


def find_knees(sidecar: dict, config: ModelConfig | None = None) -> dict[str, dict]:
    """side → knee spec (:func:`knee_spec`) for every knee the model has (see the module docstring).

    Raises UnloaderError when an override names a joint or body the model lacks.
    """
    if "joints" not in sidecar:
        return {}
    config = config or ModelConfig()
    joints = {j["name"]: j for j in sidecar["joints"]}
    bodies = set(sidecar["bodies"])
    legs = _legs(sidecar)
    knees = {}
    for side in SIDES:
        override = config.overrides(side)
        for key in ("femur_body", "tibia_body"):
            if override[key] and override[key] not in bodies:
                raise UnloaderError(f"[model] {key}_{side} = {override[key]!r}: the model has no such body "
                                    f"(bodies: {', '.join(sorted(bodies))})")
        if override["knee_joint"]:
            joint = joints.get(override["knee_joint"])
            if joint is None:
                raise UnloaderError(f"[model] knee_joint_{side} = {override['knee_joint']!r}: the model has no "
                                    f"such joint (joints: {', '.join(joints)})")
        elif override["tibia_body"]:
            joint = _moving_joint_above(override["tibia_body"], sidecar["joints"])
        else:
            path = legs.get(side, [])
            joint = next((j for j in path[1:] if _moves(j)), None)
        if joint is not None:
            knees[side] = knee_spec(sidecar, joint, side, femur=override["femur_body"] or joint["parent"],
                                    tibia=override["tibia_body"] or joint["child"])
    return knees


def _moving_joint_above(body: str, joints: list[dict]) -> dict | None:
    by_child = {j["child"]: j for j in joints}
    joint = by_child.get(body)
    while joint is not None and not _moves(joint):
        joint = by_child.get(joint["parent"])
    return joint


def no_knee_message(sidecar: dict, side: str, model_name: str) -> str:
    """The one line for a model where no knee of ``side`` was found."""
    return (f"model {model_name!r}: no {_SIDE_WORD[side]} knee found (looked for the first moving joint below "
            f"the {_SIDE_WORD[side]} hip, a joint from the pelvis whose chain reaches the feet, on the way to the "
            f"lowest body); name it in the run configuration: [model] knee_joint_{side} = \"<joint>\" "
            f"(joints: {', '.join(j['name'] for j in sidecar.get('joints', []))})")


# -- the knee frame ----------------------------------------------------------------------
def _in_tibia(sidecar: dict, joint: dict, tibia: str) -> tuple[np.ndarray, np.ndarray]:
    """Pose of the joint's child frame M in the ``tibia`` body (rigid: welded, default pose)."""
    RM, pM = _frame(joint["child_frame"])
    if tibia == joint["child"]:
        return RM, pM
    poses = body_poses(sidecar["joints"], default_values(sidecar))
    (Rc, pc), (Rt, pt) = poses[joint["child"]], poses[tibia]
    return Rt.T @ Rc @ RM, Rt.T @ (pc + Rc @ pM - pt)


def anatomical_axes(R_joint_in_tibia: np.ndarray, R_tibia: np.ndarray | None = None,
                    up: np.ndarray | None = None, right: np.ndarray | None = None) -> np.ndarray:
    """Rows ζ, η, ξ in the tibia frame: the joint frame's axes assigned to the anatomical roles.

    ξ = the joint axis closest to the subject's right, η = the remaining one closest to up
    (proximal), each signed to point that way; ζ = η × ξ (anterior). The directions are judged
    in ground with the tibia's orientation ``R_tibia`` at the reference pose (standing, every
    coordinate 0): ``up`` and ``right`` of :func:`standing_directions`, so a tibia body frame oriented
    otherwise (a converted model) gives the same knee axes. Without ``R_tibia``
    the tibia's own axes stand for them (y up, z right), as in OpenSim's models.

    Example
    -------
    >>> anatomical_axes(np.eye(3)).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    >>> R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # a tibia frame turned 90° about x
    >>> bool(np.allclose(anatomical_axes(R.T, R_tibia=R), R))  # ground x, y, z in that frame
    True
    """
    R_tibia = np.eye(3) if R_tibia is None else np.asarray(R_tibia, float)
    up = np.array([0.0, 1.0, 0.0]) if up is None else np.asarray(up, float)
    right = np.array([0.0, 0.0, 1.0]) if right is None else np.asarray(right, float)
    columns = [np.asarray(R_joint_in_tibia[:, k], float) for k in range(3)]
    in_ground = [R_tibia @ c for c in columns]
    k_xi = int(np.argmax([abs(g @ right) for g in in_ground]))
    xi = columns[k_xi] * np.sign(in_ground[k_xi] @ right)
    k_eta = max((k for k in range(3) if k != k_xi), key=lambda k: abs(in_ground[k] @ up))
    eta = columns[k_eta] * np.sign(in_ground[k_eta] @ up)
    zeta = np.cross(eta, xi)
    return np.vstack([zeta, eta, xi])


def axial_axis_in_tibia(R_tibia: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The knee's axial (proximal) direction in the tibia frame: up standing (``R_tibia`` the tibia's
    orientation at the reference pose), which is the tibia's y in OpenSim's models (then y itself, as their
    JointReaction ``fy`` takes it) and stays the same physical direction in a tibia frame oriented otherwise."""
    up_in_tibia = np.asarray(R_tibia, float).T @ up
    up_in_tibia = up_in_tibia / np.linalg.norm(up_in_tibia)
    if abs(up_in_tibia[0]) < 1e-9 and abs(up_in_tibia[2]) < 1e-9 and up_in_tibia[1] > 0:
        return np.array([0.0, 1.0, 0.0])
    return up_in_tibia


def _rotation_axes_in_tibia(joint: dict, R_M: np.ndarray, values: dict) -> list[tuple[dict, np.ndarray]]:
    """Each coordinate-driven rotation axis of the joint, as a unit vector in the tibia frame
    (its direction after the preceding rotations, at the given coordinate values)."""
    Rm, _ = joint_motion(joint, values)
    R = np.eye(3)
    out = []
    for axis in joint["axes"]:
        if axis["kind"] != "rotation":
            continue
        direction = np.asarray(axis["axis"], float) / np.linalg.norm(axis["axis"])
        if axis["coordinates"]:
            out.append((axis, R_M @ Rm.T @ R @ direction))  # F → M at q, then M → tibia
        R = R @ _rot(axis["axis"], _axis_value(axis, values))
    return out


def knee_spec(sidecar: dict, joint: dict, side: str, *, femur: str, tibia: str) -> dict:
    """The knee section of one knee joint (tibia frame, SI units): see the module docstring."""
    R_M, point = _in_tibia(sidecar, joint, tibia)
    standing = body_poses(sidecar["joints"], zero_values(sidecar))
    up, right = standing_directions(sidecar, standing)
    axes = anatomical_axes(R_M, standing[tibia][0], up, right)
    axial = axial_axis_in_tibia(standing[tibia][0], up)
    zero_flexion = {c: 0.0 for c in joint["coordinates"]}
    rotations = _rotation_axes_in_tibia(joint, R_M, zero_flexion)
    if not rotations:
        raise UnloaderError(f"knee joint {joint['name']!r} has no rotation driven by a coordinate: "
                            f"name the knee in [model] knee_joint_{side}")
    flexion_axis, _ = max(rotations, key=lambda item: (round(abs(item[1] @ axes[2]), 6),
                                                      is_identity(function_from_dict(item[0]["function"]))))
    flexion = flexion_axis["coordinates"][0]
    frontal = None
    for axis, direction in rotations:
        f = function_from_dict(axis["function"])
        if axis["coordinates"][0] != flexion and (is_identity(f) or is_negation(f)) and abs(direction @ axes[0]) > np.cos(np.radians(25)):
            frontal = axis["coordinates"][0]
            break
    if frontal is None:
        frontal = next((d["name"] for d in sidecar.get("added_dofs", []) if d.get("osim_joint") == joint["name"]), None)
    sign = 1.0 if side == "r" else -1.0
    half = 0.5 * INTERCONDYLAR_DISTANCE * sign * axes[2]
    return {
        "side": side, "joint_name": joint["name"], "femur_body": femur, "tibia_body": tibia,
        "flexion_coordinate": flexion, "frontal_dof": frontal,
        "reference_point_in_tibia": point.tolist(), "axes_in_tibia": axes.tolist(), "axial_in_tibia": axial.tolist(),
        "lateral_sign": sign,
        "contact_points_in_tibia": {"medial": (point - half).tolist(), "lateral": (point + half).tolist()},
        "source": f"joint {joint['name']!r}: reference point and axes of its frame in {tibia}",
    }


def femur_length(sidecar: dict, knee: dict, legs: dict | None = None) -> float:
    """Hip centre to knee centre (m) with every coordinate at 0 (knee extended).

    Hip centre: origin of the hip joint's child frame; knee centre: the knee reference point.
    """
    legs = _legs(sidecar) if legs is None else legs
    path = legs.get(knee["side"])
    if not path:
        raise UnloaderError(f"no hip found above knee {knee['joint_name']!r}")
    hip = path[0]
    poses = body_poses(sidecar["joints"], {})
    Rh, ph = poses[hip["child"]]
    Rt, pt = poses[knee["tibia_body"]]
    hip_centre = ph + Rh @ _frame(hip["child_frame"])[1]
    knee_centre = pt + Rt @ np.asarray(knee["reference_point_in_tibia"], float)
    return float(np.linalg.norm(knee_centre - hip_centre))


def knee_rest_values(sidecar: dict, knee: dict) -> dict[str, float]:
    """Coordinate values of the knee at rest: extended (flexion 0), the knee joint's other
    coordinates (a 6-DOF knee's adduction, rotation, translations) at the model's defaults.

    A 6-DOF contact knee such as OpenSim-JAM's implant models stores its seated pose in those
    defaults (DM: 4.1° of adduction, 8 mm along the tibia's axis, 9.6 mm medio-laterally) and an
    IK that does not solve them keeps them there; at their zeros the femur would sit off or inside the
    plateau. Every other coordinate is 0, as for a 1-DOF knee, whose motion then is extension."""
    joint = next((j for j in sidecar["joints"] if j["name"] == knee["joint_name"]), None)
    own = set(joint["coordinates"]) if joint else set()
    defaults = default_values(sidecar)
    return {name: defaults[name] for name in own if name in defaults and name != knee["flexion_coordinate"]}


def tibia_in_femur(sidecar: dict, knee: dict) -> tuple[np.ndarray, np.ndarray]:
    """Pose (R, p) of the tibia body in the femur body with the knee at rest (:func:`knee_rest_values`)."""
    poses = body_poses(sidecar["joints"], knee_rest_values(sidecar, knee))
    (Rf, pf), (Rt, pt) = poses[knee["femur_body"]], poses[knee["tibia_body"]]
    return Rf.T @ Rt, Rf.T @ (pt - pf)
