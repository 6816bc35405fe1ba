"""The unloader brace (paper section 2.3) as frames and inertias on the leg model.

The brace is an upper cuff strapped to the thigh (fixed to the femur), a lower cuff strapped
to the shank (fixed to the tibia) and a double hinge beside the knee: a passive flexion hinge
and the actuated frontal-plane hinge, whose axis is the knee's antero-posterior axis ζ and
which the hard stops limit to ±4°. Femur, brace and tibia form a closed loop; in the
kinematic tree the frontal-plane hinge *is* the knee's frontal-plane DOF (subject01's added
``knee_adduction_r``/``_l``, lenhart2015's ``knee_add_r``), so the brace torque is a
generalized force on that joint. Either knee: the hinge sits on the lateral side, at
+ξ·lateral_sign with ξ to the subject's right (lateral_sign +1 for a right knee, −1 for a
left one), so a left brace is the mirror image of a right one.

With ``BraceConfig.include_mass = False`` (default) the brace adds only frames
(``brace_upper_cuff``, ``brace_lower_cuff``, ``brace_hinge``): the model's RNEA is exactly
the OpenSim model's. With ``include_mass = True`` the cuff and hinge inertias are added to
the femur (upper cuff, hinge with its actuator: a point mass) and tibia (lower cuff) bodies.

Masses are assumptions typical of commercial unloader braces (about 0.6–1 kg in total,
e.g. Össur Unloader One ≈ 0.5 kg, DonJoy OA Fullforce ≈ 0.9 kg); cuffs are thin cylindrical
shells around the limb. Geometry (distances, radii) is an assumption too: documented
per field.

Example
-------
>>> I = cuff_inertia(0.35, 0.06, 0.12)
>>> round(float(I[1, 1]), 6)  # about the limb's long axis: m r²
0.00126
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.params import param


@dataclass(frozen=True)
class BraceConfig:
    """Brace masses and geometry, SI units, in the knee reference frame (ζ, η, ξ)."""

    include_mass: bool = param(False, "", "add the brace inertias to femur/tibia (changes RNEA)",
                               "design choice: the default keeps the OpenSim model's dynamics")
    upper_cuff_mass: float = param(0.35, "kg", "upper (thigh) cuff incl. straps",
                                   "assumption, typical unloader brace (total 0.6-1 kg)")
    lower_cuff_mass: float = param(0.30, "kg", "lower (shank) cuff incl. straps", "assumption")
    hinge_mass: float = param(0.15, "kg", "double hinge with actuator housing", "assumption")
    upper_cuff_distance: float = param(0.15, "m", "knee reference point to upper cuff centre, along +η "
                                       "(proximal)", "assumption: mid-thigh cuff")
    lower_cuff_distance: float = param(0.15, "m", "knee reference point to lower cuff centre, along −η "
                                       "(distal)", "assumption: mid-shank cuff")
    cuff_radius: float = param(0.06, "m", "cuff shell radius (limb radius)", "assumption")
    cuff_height: float = param(0.12, "m", "cuff shell height along the limb", "assumption")
    hinge_offset: float = param(0.06, "m", "hinge distance from the knee reference point along the "
                                "medio-lateral axis ξ, lateral side", "assumption: lateral upright")
    hard_stop: float = param(math.radians(4.0), "rad", "frontal-plane hinge hard stops ±", "paper section 2.3")

    def __post_init__(self):
        lengths = ("upper_cuff_distance", "lower_cuff_distance", "cuff_radius", "cuff_height", "hinge_offset", "hard_stop")
        for name in ("upper_cuff_mass", "lower_cuff_mass", "hinge_mass", *lengths):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                from pipeline.errors import UnloaderError

                raise UnloaderError(f"brace.{name} must be a non-negative number, not {value!r}")


def cuff_inertia(mass: float, radius: float, height: float) -> np.ndarray:
    """Inertia (kg m²) about the COM of a thin cylindrical shell whose axis is η (index 1).

    I_ηη = m r², I_ζζ = I_ξξ = m (r²/2 + h²/12).
    """
    transverse = mass * (radius**2 / 2 + height**2 / 12)
    return np.diag([transverse, mass * radius**2, transverse])


def brace_parts(config: BraceConfig, lateral_sign: float) -> dict[str, tuple[str, float, np.ndarray, np.ndarray]]:
    """Each brace part: (segment 'femur' | 'tibia', mass, COM in the knee frame, inertia about COM
    in the knee frame). ``lateral_sign`` is +1 when +ξ points laterally (right leg)."""
    hinge = np.array([0.0, 0.0, lateral_sign * config.hinge_offset])
    upper = np.array([0.0, config.upper_cuff_distance, 0.0])
    lower = np.array([0.0, -config.lower_cuff_distance, 0.0])
    return {
        "brace_upper_cuff": ("femur", config.upper_cuff_mass, upper,
                             cuff_inertia(config.upper_cuff_mass, config.cuff_radius, config.cuff_height)),
        "brace_lower_cuff": ("tibia", config.lower_cuff_mass, lower,
                             cuff_inertia(config.lower_cuff_mass, config.cuff_radius, config.cuff_height)),
        "brace_hinge": ("femur", config.hinge_mass, hinge, np.zeros((3, 3))),  # point mass
    }


def frontal_inertia(kmodel, q=None) -> tuple[float, float, float]:
    """(I_ζ, I_η, I_ξ) in kg m² of femur + upper cuff + hinge about the knee reference point.

    The femur is the Pinocchio body carrying the femur (for lenhart2015 femur_r with the
    welded femur_distal_r); the brace parts are those of ``kmodel.brace`` (BraceConfig
    defaults if the model was loaded without a brace), added once whether or not
    ``include_mass`` put them into the model. Axes are the knee frame's (ζ antero-posterior,
    η axial, ξ medio-lateral) at configuration ``q`` (default: the model's default pose with the
    knee extended, :meth:`extended_configuration`), by the parallel-axis theorem. These are the I_bζ, I_bη of paper Eq. 10.

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> I_zeta, I_eta, I_xi = frontal_inertia(load_model("subject01", geometry=False))
    >>> 0.3 < I_zeta < 1.5 and I_eta < I_zeta
    True
    """
    import pinocchio as pin

    model = kmodel.model
    data = kmodel.data()
    pin.framesForwardKinematics(model, data, kmodel.extended_configuration() if q is None else np.asarray(q, float))
    knee = data.oMf[kmodel.knee_frame_id]
    femur_joint = model.frames[kmodel.body_frame(kmodel.knee.femur_body)].parentJoint
    total = data.oMi[femur_joint].act(model.inertias[femur_joint])  # in world, about world origin
    config = kmodel.brace or BraceConfig()
    if kmodel.brace is None or not config.include_mass:
        for segment, mass, com, inertia in brace_parts(config, kmodel.knee.lateral_sign).values():
            if segment == "femur" and mass > 0:
                total += knee.act(pin.Inertia(mass, np.asarray(com, float), inertia))
    local = knee.actInv(total)
    I_about_point = local.inertia + local.mass * _skew_square(local.lever)
    return float(I_about_point[0, 0]), float(I_about_point[1, 1]), float(I_about_point[2, 2])


def _skew_square(c: np.ndarray) -> np.ndarray:
    """Parallel-axis term: I_O = I_C + m (|c|² 1 − c cᵀ)."""
    c = np.asarray(c, float)
    return np.dot(c, c) * np.eye(3) - np.outer(c, c)


BRACE_RGBA = np.array([0.15, 0.45, 0.85, 0.45])  # translucent blue: the leg stays visible
HINGE_RGBA = np.array([0.2, 0.2, 0.2, 1.0])


def brace_visuals(kmodel) -> list:
    """Display geometry of the brace on its frames: cuffs as thin cylinders, the hinge as a box.

    The cuffs are drawn as open-looking translucent cylinders of ``cuff_radius`` and
    ``cuff_height`` around the limb's long axis η; the double hinge as a 30 × 60 × 20 mm box
    (antero-posterior × axial × medio-lateral) beside the knee. Display only: the inertias
    are :func:`brace_parts`'.

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> [g.name for g in brace_visuals(load_model("subject01", geometry=False))]
    ['brace_upper_cuff_visual', 'brace_lower_cuff_visual', 'brace_hinge_visual']
    """
    import coal
    import pinocchio as pin

    config = kmodel.brace or BraceConfig()
    model = kmodel.model
    long_axis_to_z = pin.SE3(pin.utils.rotate("x", -math.pi / 2), np.zeros(3))  # cylinder axis Z → η (+y)
    shapes = {
        "brace_upper_cuff": (coal.Cylinder(config.cuff_radius, config.cuff_height), long_axis_to_z, BRACE_RGBA),
        "brace_lower_cuff": (coal.Cylinder(config.cuff_radius, config.cuff_height), long_axis_to_z, BRACE_RGBA),
        "brace_hinge": (coal.Box(0.03, 0.06, 0.02), pin.SE3.Identity(), HINGE_RGBA),
    }
    visuals = []
    for frame_name, (shape, offset, rgba) in shapes.items():
        if not model.existFrame(frame_name):
            continue
        frame_id = model.getFrameId(frame_name)
        frame = model.frames[frame_id]
        geometry = pin.GeometryObject(f"{frame_name}_visual", frame.parentJoint, frame_id, frame.placement * offset, shape)
        geometry.meshColor = rgba
        visuals.append(geometry)
    return visuals
