"""Contact stage: medial/lateral tibiofemoral contact forces and penetration depths.

Physics (paper Eq. 2, METHOD.md "Contact model" and "Medial/lateral distribution"):

* The compressive tibiofemoral force ``F_axial`` (N) and the frontal-plane knee moment
  ``M_add`` (N·m, positive = adduction moment, loads the medial side) are shared between the
  condyles by frontal force and moment balance about the knee reference point, with arms
  ``r_MA``, ``r_LA`` (m) from that point to the medial and lateral contact points. When one
  condyle would lift off, the opposite collateral soft tissue in tension carries the rest of
  the moment and the loaded compartment takes its tension (:func:`frontal_balance`), so
  ``MCF r_MA − LCF r_LA + tissue_moment = M_add`` on every frame.
* ``F_axial``: the trial's OpenSim JointReaction (columns of the model's knee joint) or the
  muscle-group estimate from the leg's RNEA moments (:mod:`pipeline.knee_compression`);
  ``M_add``: the RNEA net knee adduction moment by default (docs/compressive_force.md).
* Each compartment obeys the two-layer viscoelastic law: cartilage ``K1 δ^n`` up to the
  remaining cartilage thickness ``h_s1`` (the critical depth), then bone ``K2 (δ−h_s1)^n`` on
  top, plus Hunt–Crossley damping ``B_c(δ) δ̇ = 1.5 α F_el(δ) δ̇``.
* The penetration depth δ (m) follows quasi-statically by inverting the law, or by the
  forward dynamics of the femur's axial DOF, ``m δ̈ = F_load − F_contact(δ, δ̇)``.

Everything here is SI (N, N·m, m, s) and vectorised over frames. The parameter choices and
their literature sources are in ``docs/contact_parameters.md``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.knee_compression import CompressionConfig, compression_from_dynamics
from pipeline.params import param, quantity
from pipeline.units import STANDARD_GRAVITY as G  # m/s², for body weights

log = logging.getLogger(__name__)

_SOURCE_K1 = (
    "calibrated effective Hertz stiffness of a thin cartilage layer: cartilage approach of "
    "0.3-1 mm under 1-4 BW compartment loads (in vivo ~10-25 % strain of 2-2.5 mm layers, "
    "Liu et al. 2010 J Biomech; Hertz n = 1.5 as in Machado et al. 2011 Proc IMechE K); "
    "see docs/contact_parameters.md"
)


@dataclass(frozen=True)
class ContactConfig:
    """Parameters of the contact stage (two-layer law, arms, femur axial dynamics).

    Example
    -------
    >>> cfg = ContactConfig()
    >>> round(cfg.h_s1 * 1e3, 3), round(cfg.r_MA * 1e3, 1), round(cfg.r_LA * 1e3, 1)
    (0.5, 20.0, 20.0)
    """

    K1: float = param(8.0e7, "N/m^1.5", "cartilage-layer stiffness of Eq. 2 (per compartment)", _SOURCE_K1)
    K2: float = param(
        1.6e9,
        "N/m^1.5",
        "bone-layer stiffness of Eq. 2 (subchondral bone on bone), K2 = 20 K1",
        "subchondral bone is one to two orders of magnitude stiffer than cartilage "
        "(cartilage 5-15 MPa, Bei & Fregly 2004; subchondral/trabecular bone 0.3-2 GPa); "
        "the ratio 20 is the low end, kept moderate so that bone penetration stays resolvable",
    )
    n: float = param(1.5, "", "force-law exponent (Hertz)", "Hertz contact; Hunt & Crossley 1975; Machado et al. 2011")
    alpha: float = param(
        0.2,
        "s/m",
        "Hunt-Crossley damping factor: B_c(δ) = 1.5 α F_el(δ)",
        "Hunt & Crossley 1975 (α = (1-e)/v for restitution e); cartilage-contact multibody "
        "models use e ≈ 0.9 at ~0.5 m/s impacts (Machado et al. 2011)",
    )
    healthy_cartilage_m: float = param(2.0e-3, "m", "healthy cartilage thickness (medial)", "paper §3 (h_s1 = 0.5 mm at 75 % OA)")
    oa_fraction: float = param(0.75, "", "P_OA: lost fraction of the medial cartilage", "paper §3, 75 % KOA")
    h_s1_m: float | None = param(
        None, "m", "critical depth of the medial layer; None = healthy_cartilage_m·(1 − oa_fraction)", "paper §3"
    )
    lateral_cartilage_m: float = param(
        2.0e-3,
        "m",
        "cartilage layer of the lateral compartment: healthy (medial OA leaves the lateral "
        "compartment healthy; the paper notes it is the thicker one); 0.5e-3 = OA on both sides",
        "paper §4 (lateral compartment thicker, ref. [53])",
    )
    intercondylar_distance_m: float = param(0.040, "m", "distance between the medial and lateral contact points", "Lerner et al. 2015")
    medial_arm_fraction: float = param(0.5, "", "share of the intercondylar distance on the medial side", "Lerner et al. 2015 (equal split)")
    arms: str = param("auto", "", "'auto' (mesh arms when the model carries knee meshes, else fixed), 'fixed' "
                      "(intercondylar distance) or 'mesh' (per frame from the MR-derived femur and tibia meshes, "
                      "pipeline.contact_arms)", "docs/compressive_force.md, evidence table")
    mesh_point: str = param(
        "patch", "", "mesh arms: 'patch' (area-weighted centre of the plateau within mesh_band_m of first "
        "touch) or 'closest' (coal closest points; jumpy frame to frame)", "pipeline/contact_arms.py",
    )
    mesh_band_m: float = param(
        1.0e-3, "m", "mesh arms: approach defining the contact patch (1 mm gives patches of about the "
        "area OpenSim JAM's elastic-foundation contact reports)", "tests/contact/test_contact_arms.py JAM comparison",
    )
    femur_mass_kg: float = param(3.0, "kg", "effective mass of the femur's axial DOF", "paper §3 (femur mass 3 kg)")
    r_quad_m: float = param(
        0.045,
        "m",
        "patellar-tendon moment arm of the muscle-equivalent axial-force estimate",
        "Schipplein & Andriacchi 1991; Winby et al. 2009 (4-5 cm)",
    )
    penetration: str = param("quasi_static", "", "'quasi_static' (invert Eq. 2) or 'dynamic' (femur axial forward dynamics)")
    axial_source: str = param(
        "auto", "", "F_axial: 'auto' (the trial's OpenSim JointReaction file when it has one with the braced "
        "knee's columns, else the muscle-group estimate from the RNEA moments), 'joint_reaction' (the file; an "
        "error without it) or 'estimate' (the estimate, also when the trial has a JointReaction file)",
        "docs/compressive_force.md: a JointReaction of the subject's own model is the user's best knowledge of "
        "the muscles (instrumented-implant data: 0.34/0.29 BW medial/lateral RMSE with it, 0.35/0.47 without, "
        "issue #13); static optimisation of a generic model runs high (subject01 4.39 vs 4.07 BW estimate)",
    )
    estimate: str = param(
        "muscle_groups", "", "the no-JointReaction F_axial: 'muscle_groups' (gastrocnemius, hamstrings, rectus "
        "femoris, vasti from the hip, knee and ankle moments: pipeline.knee_compression) or 'single_muscle' "
        "(|F_inter| + |M_flex|/r_quad, the earlier estimate)", "docs/compressive_force.md",
    )
    compression: CompressionConfig = param(
        CompressionConfig(), "", "moment arms and shares of the muscle-group estimate", "pipeline/knee_compression.py"
    )
    muscle_frontal_moment: bool = param(
        True, "", "add the knee-crossing muscles' frontal moment (each muscle group's pull at its "
        "mediolateral place, pipeline.knee_compression) to the net adduction moment the condyles carry",
        "Schipplein & Andriacchi 1991; Winby et al. 2009 J Biomech 42:2294 (muscles' moments about each contact point)",
    )
    moment_source: str = param(
        "net",
        "",
        "M_add when the trial has a JointReaction file: 'net' (the RNEA net knee adduction moment) or "
        "'joint_reaction' (its frontal moment mx: with a 1-DOF knee it is the constraint moment, muscles' "
        "frontal moments included, 71 N·m against a 15 N·m net KAM on subject01)",
        "docs/compressive_force.md, evidence table",
    )

    def __post_init__(self):
        positive = ("K1", "K2", "n", "healthy_cartilage_m", "intercondylar_distance_m", "femur_mass_kg", "r_quad_m")
        for name in positive:
            if not getattr(self, name) > 0:
                raise UnloaderError(f"contact.{name} must be positive, not {getattr(self, name)}")
        if self.alpha < 0:
            raise UnloaderError(f"contact.alpha must be >= 0, not {self.alpha}")
        if not 0 <= self.oa_fraction < 1:
            raise UnloaderError(f"contact.oa_fraction must be in [0, 1), not {self.oa_fraction}")
        if not 0 < self.medial_arm_fraction < 1:
            raise UnloaderError(f"contact.medial_arm_fraction must be in (0, 1), not {self.medial_arm_fraction}")
        if self.arms not in ("fixed", "mesh", "auto"):
            raise UnloaderError(f"contact.arms must be 'auto', 'fixed' or 'mesh', not {self.arms!r}")
        if self.axial_source not in ("auto", "joint_reaction", "estimate"):
            raise UnloaderError(f"contact.axial_source must be 'auto', 'joint_reaction' or 'estimate', not {self.axial_source!r}")
        if self.estimate not in ("muscle_groups", "single_muscle"):
            raise UnloaderError(f"contact.estimate must be 'muscle_groups' or 'single_muscle', not {self.estimate!r}")
        if self.penetration not in ("quasi_static", "dynamic"):
            raise UnloaderError(f"contact.penetration must be 'quasi_static' or 'dynamic', not {self.penetration!r}")
        if self.mesh_point not in ("patch", "closest"):
            raise UnloaderError(f"contact.mesh_point must be 'patch' or 'closest', not {self.mesh_point!r}")
        if not self.mesh_band_m > 0:
            raise UnloaderError(f"contact.mesh_band_m must be positive, not {self.mesh_band_m}")
        if self.moment_source not in ("joint_reaction", "net"):
            raise UnloaderError(f"contact.moment_source must be 'joint_reaction' or 'net', not {self.moment_source!r}")
        for name in ("h_s1_m", "lateral_cartilage_m"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise UnloaderError(f"contact.{name} must be positive, not {value}")

    @property
    def h_s1(self) -> float:
        """Critical depth of the medial (OA) compartment, m: 2 mm · (1 − 0.75) = 0.5 mm by default."""
        return self.h_s1_m if self.h_s1_m is not None else self.healthy_cartilage_m * (1.0 - self.oa_fraction)

    @property
    def h_lateral(self) -> float:
        """Cartilage layer of the lateral compartment, m (healthy 2 mm by default)."""
        return self.lateral_cartilage_m

    @property
    def r_MA(self) -> float:
        """Medial arm, m (20 mm by default)."""
        return self.intercondylar_distance_m * self.medial_arm_fraction

    @property
    def r_LA(self) -> float:
        """Lateral arm, m (20 mm by default)."""
        return self.intercondylar_distance_m * (1.0 - self.medial_arm_fraction)


# --------------------------------------------------------------------------- force law


def elastic_force(delta, cfg: ContactConfig, h_s1: float | None = None) -> np.ndarray:
    """Elastic part of Eq. 2, N: ``K1 δ^n`` (δ ≤ h_s1), ``K1 h_s1^n + K2 (δ−h_s1)^n`` beyond; 0 for δ ≤ 0.

    ``h_s1`` defaults to the medial critical depth ``cfg.h_s1``.

    Example
    -------
    >>> cfg = ContactConfig()
    >>> round(float(elastic_force(0.5e-3, cfg)), 1)  # K1 h_s1^1.5: the cartilage layer's capacity
    894.4
    """
    h = cfg.h_s1 if h_s1 is None else h_s1
    d = np.asarray(delta, dtype=float)
    cartilage = cfg.K1 * np.clip(d, 0.0, h) ** cfg.n
    bone = cfg.K2 * np.clip(d - h, 0.0, None) ** cfg.n
    return cartilage + bone


def contact_force(delta, delta_dot, cfg: ContactConfig, h_s1: float | None = None) -> np.ndarray:
    """Two-layer viscoelastic contact force (paper Eq. 2), N.

    ``F = F_el(δ) + B_c(δ) δ̇`` with Hunt–Crossley damping ``B_c(δ) = 1.5 α F_el(δ)``, which
    vanishes with the contact so the force is continuous at first touch; the result is
    clamped at zero (a contact does not pull). δ in m, δ̇ in m/s; δ ≤ 0 is no contact.

    Example
    -------
    >>> cfg = ContactConfig()
    >>> float(contact_force(-1e-4, 0.1, cfg)), float(contact_force(1e-4, 0.0, cfg)) > 0
    (0.0, True)
    """
    f_el = elastic_force(delta, cfg, h_s1)
    force = f_el * (1.0 + 1.5 * cfg.alpha * np.asarray(delta_dot, dtype=float))
    return np.maximum(force, 0.0)


def penetration_from_force(force, cfg: ContactConfig, h_s1: float | None = None) -> np.ndarray:
    """Quasi-static (δ̇ = 0) inverse of Eq. 2: the penetration depth, m, carrying ``force`` N.

    ``δ = (F/K1)^(1/n)`` up to the layer's capacity ``K1 h_s1^n``, then
    ``h_s1 + ((F − K1 h_s1^n)/K2)^(1/n)``; ``F ≤ 0`` gives 0 (no contact).

    Example
    -------
    >>> cfg = ContactConfig()
    >>> d = penetration_from_force([0.0, 500.0, 3000.0], cfg)
    >>> bool(np.allclose(elastic_force(d, cfg), [0.0, 500.0, 3000.0]))
    True
    """
    h = cfg.h_s1 if h_s1 is None else h_s1
    f = np.clip(np.asarray(force, dtype=float), 0.0, None)
    capacity = cfg.K1 * h**cfg.n
    in_cartilage = (np.minimum(f, capacity) / cfg.K1) ** (1.0 / cfg.n)
    in_bone = (np.clip(f - capacity, 0.0, None) / cfg.K2) ** (1.0 / cfg.n)
    return np.where(f <= capacity, in_cartilage, h + in_bone)


def healthy_penetration(force, cfg: ContactConfig) -> np.ndarray:
    """δ_H, m: penetration of the healthy knee (2 mm cartilage, same K1, K2) under ``force`` N (Eq. 8).

    Example
    -------
    >>> cfg = ContactConfig()
    >>> round(float(healthy_penetration(894.4, cfg)) * 1e3, 3)  # below 2 mm: pure cartilage
    0.5
    """
    return penetration_from_force(force, cfg, h_s1=cfg.healthy_cartilage_m)


# --------------------------------------------------------------------------- distribution


@dataclass
class FrontalBalance:
    """Frontal-plane balance of one knee load: the contact forces and the soft-tissue tension, per frame.

    ``tissue_force`` N: tension of the collateral soft tissue that carries the frontal moment
    the condyles cannot (> 0 lateral structures, < 0 medial ones; 0 when both condyles touch);
    ``tissue_moment`` N·m (same sign convention as M_add): its moment about the knee point, so
    that ``medial r_MA − lateral r_LA + tissue_moment = M_add`` holds on every frame.
    """

    medial: np.ndarray
    lateral: np.ndarray
    tissue_force: np.ndarray
    tissue_moment: np.ndarray


def frontal_balance(F_axial, M_add, r_MA, r_LA, r_tissue_medial=None, r_tissue_lateral=None) -> FrontalBalance:
    """Medial and lateral contact forces, N, and the soft-tissue tension at condylar lift-off.

    Both condyles in contact: ``F_med + F_lat = F_axial`` and ``F_med r_MA − F_lat r_LA = M_add``
    (an adduction moment loads the medial side), so ``F_med = (F_axial r_LA + M_add)/(r_MA + r_LA)``.
    When that would make one compartment negative, the condyle lifts off and the moment it
    cannot carry is balanced by the opposite collateral soft tissue in tension (Schipplein &
    Andriacchi 1991, J Orthop Res 9:113): lateral lift-off (``M_add > F_axial r_MA``) stretches
    the lateral structures (LCL, iliotibial band, posterolateral capsule) at arm ``r_tissue_lateral``
    (default ``r_LA``), whose tension T pulls the femur onto the medial condyle, so
    ``F_med = F_axial + T`` and ``F_med r_MA + T r_T = M_add``: ``T = (M_add − F_axial r_MA)/(r_MA + r_T)``.
    Medial lift-off mirrors it with the medial structures. With no compression
    (``F_axial ≤ 0``, a distracted knee) both forces are 0 and the tissue carries all of
    ``M_add``. Arms in m (scalars or per frame), forces in N.

    Example
    -------
    >>> b = frontal_balance(1000.0, 30.0, 0.02, 0.02)  # 30 N·m > 1000 N × 20 mm: lateral lift-off
    >>> float(b.medial), float(b.lateral), float(b.tissue_force), float(b.tissue_moment)
    (1250.0, 0.0, 250.0, 5.0)
    """
    F = np.asarray(F_axial, dtype=float)
    M = np.asarray(M_add, dtype=float)
    r_m = np.asarray(r_MA, dtype=float)
    r_l = np.asarray(r_LA, dtype=float)
    if np.any(r_m <= 0) or np.any(r_l <= 0):
        raise UnloaderError("contact arms r_MA, r_LA must be positive")
    r_tm = r_m if r_tissue_medial is None else np.asarray(r_tissue_medial, dtype=float)
    r_tl = r_l if r_tissue_lateral is None else np.asarray(r_tissue_lateral, dtype=float)
    if np.any(r_tm <= 0) or np.any(r_tl <= 0):
        raise UnloaderError("soft-tissue arms must be positive")
    F, M, r_m, r_l, r_tm, r_tl = np.broadcast_arrays(F, M, r_m, r_l, r_tm, r_tl)
    compressed = F > 0
    medial = (F * r_l + M) / (r_m + r_l)
    lateral = F - medial
    tension_lat = np.where(compressed & (lateral < 0), (M - F * r_m) / (r_m + r_tl), 0.0)
    tension_med = np.where(compressed & (medial < 0), (-M - F * r_l) / (r_l + r_tm), 0.0)
    medial = np.where(lateral < 0, F + tension_lat, np.where(medial < 0, 0.0, medial))
    lateral = np.where(tension_med > 0, F + tension_med, np.maximum(lateral, 0.0))
    medial = np.where(compressed, medial, 0.0)
    lateral = np.where(compressed, lateral, 0.0)
    tissue_force = tension_lat - tension_med
    tissue_moment = M - (medial * r_m - lateral * r_l)  # = T r_T at lift-off, M when distracted, 0 otherwise
    return FrontalBalance(medial, lateral, tissue_force, tissue_moment)


def distribute(F_axial, M_add, r_MA, r_LA) -> tuple[np.ndarray, np.ndarray]:
    """Medial and lateral contact forces, N, by frontal force and moment balance (:func:`frontal_balance`).

    ``F_med + F_lat = F_axial`` and ``F_med r_MA − F_lat r_LA = M_add`` while both condyles touch;
    at lift-off the collateral soft tissue carries the rest of the moment and the loaded
    compartment takes its tension on top of ``F_axial``. Arms in m, scalars or per-frame arrays.

    Example
    -------
    >>> medial, lateral = distribute(2000.0, 10.0, 0.02, 0.02)  # 10 N·m shifts 10/0.04 = 250 N
    >>> float(medial), float(lateral)
    (1250.0, 750.0)
    """
    balance = frontal_balance(F_axial, M_add, r_MA, r_LA)
    return balance.medial, balance.lateral


def arms_from_contact_points(medial_point, lateral_point, knee_point, ml_axis) -> tuple[np.ndarray, np.ndarray]:
    """Contact arms r_MA, r_LA, m, from contact points (hook for the mesh-based arms).

    The arms are the medio-lateral offsets of the medial and lateral contact points from the
    knee reference point, measured along ``ml_axis`` (pointing from medial to lateral, e.g.
    the tibia's +Z for a right knee; normalised here). Points (3,) or (N, 3), m. A contact
    point on the wrong side of the reference point is an error.

    Example
    -------
    >>> r_m, r_l = arms_from_contact_points([0.0, 0.0, -0.018], [0.0, 0.0, 0.022], [0.0, 0.0, 0.0], [0, 0, 1])
    >>> round(float(r_m), 6), round(float(r_l), 6)
    (0.018, 0.022)
    """
    axis = np.asarray(ml_axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    knee = np.asarray(knee_point, dtype=float)
    r_m = -np.sum((np.asarray(medial_point, dtype=float) - knee) * axis, axis=-1)
    r_l = np.sum((np.asarray(lateral_point, dtype=float) - knee) * axis, axis=-1)
    if np.any(r_m <= 0) or np.any(r_l <= 0):
        raise UnloaderError("a contact point lies on the wrong side of the knee reference point")
    return r_m, r_l


# --------------------------------------------------------------------------- joint loads


@dataclass
class KneeLoads:
    """Compressive tibiofemoral force, N, and frontal moment, N·m (+ loads medial), with their sources.

    ``M_add`` is the moment the condyles (and at lift-off the collateral tissue) carry: the net
    external knee adduction moment plus ``M_muscle``, the frontal moment of the knee-crossing
    muscles' pull (0 when it is not modelled).
    """

    time: np.ndarray
    F_axial: np.ndarray
    M_add: np.ndarray
    sources: dict[str, str]
    M_muscle: np.ndarray | None = None
    F_estimate: np.ndarray | None = None  # N, the muscle-group estimate when F_axial is a JointReaction file's
    from_file: np.ndarray | None = None  # per frame: F_axial from the JointReaction file (else the estimate)


def frontal_moment_sign(side: str) -> float:
    """Sign s with ``M_add = s · mx`` for an OpenSim knee reaction moment on the tibia, in the tibia frame.

    OpenSim's tibia frame: X anterior, Y proximal, Z to the subject's right (lateral for a right
    knee, medial for a left one). A positive X moment on the right tibia turns its distal end
    medially (toward −Z): the reaction that resists an external adduction moment is negative,
    so s = −1. Mirroring the leg in the sagittal plane (Z → −Z) flips the X component of a
    moment, so the left knee has s = +1.

    Example
    -------
    >>> frontal_moment_sign("r"), frontal_moment_sign("l")
    (-1.0, 1.0)
    """
    if side not in ("r", "l"):
        raise UnloaderError(f"side must be 'r' or 'l', not {side!r}")
    return -1.0 if side == "r" else 1.0


def knee_loads_from_joint_reaction(table, side: str = "r", joint_name: str | None = None, tibia_body: str | None = None,
                                   need_moment: bool = True, axial_axis=None) -> KneeLoads:
    """F_axial and M_add from an OpenSim JointReaction table (knee reaction on the tibia, in the tibia).

    Columns ``<joint>_on_<tibia>_in_<tibia>_fy`` and ``..._mx``, with the joint and child body
    from the model (``kmodel.knee``: ``knee_r``/``tibia_r``, ``walker_knee_l``/``tibia_l``, ...;
    default ``knee_<side>``, ``tibia_<side>``). The femur pushes the tibia down, so the
    compressive force is ``F_axial = −fy``; ``M_add = s·mx`` with s from :func:`frontal_moment_sign`.
    Check: subject01 walk1 peaks at fy = −3125 N, mx = −71 N·m at 1.2 s (late stance,
    adduction). A table expressed in ground (``..._in_ground_``) is refused with the fix: its
    components need the tibia's orientation (a run re-expresses it with the model's kinematics
    first: :mod:`pipeline.joint_reaction_frames`). ``need_moment=False``: only ``fy`` is needed
    (M_add comes from elsewhere) and a table without ``mx`` gives M_add = NaN. ``axial_axis``: the knee
    axial direction in the tibia frame (``kmodel.knee.axial``): F_axial = −(fx, fy, fz)·axis, for a tibia
    body frame oriented otherwise than OpenSim's (for OpenSim's models the axis is y: −fy).
    ``table`` has ``time``, ``columns`` and ``column(name)``.

    Example
    -------
    >>> from types import SimpleNamespace
    >>> t = SimpleNamespace(time=np.array([0.0]), columns=["knee_r_on_tibia_r_in_tibia_r_fy",
    ...     "knee_r_on_tibia_r_in_tibia_r_mx"], column=lambda c: {"knee_r_on_tibia_r_in_tibia_r_fy":
    ...     np.array([-3000.0]), "knee_r_on_tibia_r_in_tibia_r_mx": np.array([-60.0])}[c])
    >>> loads = knee_loads_from_joint_reaction(t)
    >>> float(loads.F_axial[0]), float(loads.M_add[0])
    (3000.0, 60.0)
    """
    sign = frontal_moment_sign(side)
    joint, body, prefix = knee_reaction_columns(side, joint_name, tibia_body)
    wanted = [prefix + c for c in (("fy", "mx") if need_moment else ("fy",))]
    file = getattr(table, "path", None)
    if need_moment and prefix + "fy" in table.columns and prefix + "mx" not in table.columns:
        raise UnloaderError(
            f"the JointReaction file gives {joint}'s force but not its moment on {body} (a load on the femur is about "
            f"the femur's joint frame): moment_source = 'joint_reaction' needs the load on the tibia, re-run "
            f"JointReaction with apply_on_bodies = child", file=file,
        )
    if not all(c in table.columns for c in wanted):
        in_ground = f"{joint}_on_{body}_in_ground_fy"
        if in_ground in table.columns:
            raise UnloaderError(
                f"joint reaction table expresses {joint} in ground ({in_ground}); the contact stage needs it in "
                f"the tibia: re-run JointReaction with express_in_frame = child (columns {', '.join(wanted)})",
                file=file,
            )
        knee_like = [c for c in table.columns if c.endswith("_fy") and "knee" in c.lower()]
        raise UnloaderError(
            f"joint reaction table lacks {', '.join(c for c in wanted if c not in table.columns)} (the model's "
            f"knee joint {joint!r} on child body {body!r}); knee columns present: {', '.join(knee_like) or 'none'}",
            file=file,
        )
    F_axial = -np.asarray(table.column(prefix + "fy"), dtype=float)
    eta = None if axial_axis is None else np.asarray(axial_axis, dtype=float)
    if eta is not None and not np.array_equal(eta, [0.0, 1.0, 0.0]) and all(prefix + c in table.columns for c in ("fx", "fz")):
        force = np.column_stack([np.asarray(table.column(prefix + c), dtype=float) for c in ("fx", "fy", "fz")])
        F_axial = -(force @ eta)
    if prefix + "mx" in table.columns:
        M_add = sign * np.asarray(table.column(prefix + "mx"), dtype=float)
    else:
        M_add = np.full_like(F_axial, np.nan)  # not given (a load on the femur); the net moment is used
    sources = {"F_axial": f"OpenSim JointReaction {prefix}fy (F_axial = -fy)",
               "M_add": f"OpenSim JointReaction {prefix}mx (M_add = {'-' if sign < 0 else '+'}mx)"}
    return KneeLoads(np.asarray(table.time, dtype=float), F_axial, M_add, sources)


def knee_reaction_columns(side: str, joint_name: str | None, tibia_body: str | None) -> tuple[str, str, str]:
    """(joint, child body, column prefix) of the knee's reaction on the tibia in the tibia:
    ``<joint>_on_<tibia>_in_<tibia>_``; default ``knee_<side>`` on ``tibia_<side>``."""
    joint = joint_name or f"knee_{side}"
    body = tibia_body or f"tibia_{side}"
    return joint, body, f"{joint}_on_{body}_in_{body}_"


def _warn_if_jointreaction_is_shorter(table, jr_time: np.ndarray, time: np.ndarray, filled: bool) -> None:
    """One warning when the JointReaction file covers less than the analysed window: outside it
    F_axial is the muscle-group estimate (``filled``), or the contact stage, and everything after
    it, run on the file's part only (no estimate to fill with)."""
    if len(jr_time) == 0 or len(time) < 2:
        return
    step = float(np.median(np.diff(time)))
    if jr_time[0] > time[0] + step or jr_time[-1] < time[-1] - step:
        where = f"{table.path}: " if getattr(table, "path", None) else ""
        rest = ("F_axial is the muscle-group estimate (IK + GRF) outside it" if filled else
                "the compartment loads, the correction and the brace torque are found on that part only")
        log.warning("%sthe JointReaction file covers %.3g-%.3g s of the analysed %.3g-%.3g s: %s",
                    where, jr_time[0], jr_time[-1], time[0], time[-1], rest)


def _has_knee_columns(table, side: str, joint_name: str | None, tibia_body: str | None) -> bool:
    """Whether a JointReaction table holds the braced knee (``axial_source = 'auto'``).

    A table of another joint (often the other knee only) is set aside with a warning and the
    estimate is used; a table of this knee expressed in ground is an error with its fix
    (:func:`knee_loads_from_joint_reaction`), since the user meant it for this knee.
    """
    joint, body, prefix = knee_reaction_columns(side, joint_name, tibia_body)
    if prefix + "fy" in table.columns:
        return True
    if f"{joint}_on_{body}_in_ground_fy" in table.columns:
        return True  # refused with the fix by knee_loads_from_joint_reaction
    knee_like = [c for c in table.columns if c.endswith("_fy") and "knee" in c.lower()]
    where = f"{table.path}: " if getattr(table, "path", None) else ""
    hint = ""
    if any(c.startswith(f"{joint}_on_") for c in knee_like):
        hint = f" (the braced knee is reported on another body or frame: re-run JointReaction with apply_on_bodies = child, express_in_frame = child)"
    log.warning(
        "%sthe JointReaction file has no columns of the braced knee (%s_on_%s_in_%s_fy/mx; knee columns present: %s)%s: "
        "F_axial from the muscle-group estimate", where, joint, body, body, ", ".join(knee_like) or "none", hint,
    )
    return False


def muscle_equivalent_axial_force(F_inter_axial, M_flex, r_quad: float = 0.045) -> np.ndarray:
    """Muscle-equivalent compressive knee force, N: ``|F_inter,axial| + |M_flex| / r_quad``.

    The net (intersegmental) axial force plus the force of one equivalent muscle that balances
    the net flexion-extension moment ``M_flex`` (N·m) with moment arm ``r_quad`` (m, the
    patellar-tendon arm, ~0.04–0.05 m: Schipplein & Andriacchi 1991, Winby et al. 2009). It
    ignores co-contraction, so it underestimates the JointReaction force in mid-stance.

    Example
    -------
    >>> float(muscle_equivalent_axial_force(700.0, 45.0, 0.045))
    1700.0
    """
    return np.abs(np.asarray(F_inter_axial, dtype=float)) + np.abs(np.asarray(M_flex, dtype=float)) / r_quad


def knee_loads_from_trial(
    trial=None,
    *,
    time=None,
    side: str = "r",
    cfg: ContactConfig | None = None,
    intersegmental_axial_force=None,
    knee_flexion_moment=None,
    knee_adduction_moment=None,
    moment_source: str | None = None,
    dynamics=None,
    joint_name: str | None = None,
    tibia_body: str | None = None,
    leg_senses: dict[str, float] | None = None,
    leg_columns: dict[str, str | None] | None = None,
    axial_axis=None,
) -> KneeLoads:
    """The knee's F_axial (N) and M_add (N·m) for the contact stage, recording their source.

    F_axial: the trial's OpenSim JointReaction table (columns of the model's knee ``joint_name``
    on ``tibia_body``) when it has one and ``cfg.axial_source`` is ``'auto'`` (the default; a
    table without the braced knee's columns is set aside with a warning) or ``'joint_reaction'``,
    or when the table is all there is (no ``dynamics``, no ``intersegmental_axial_force``); the
    muscle-group estimate is then kept as ``F_estimate`` for comparison. Otherwise the
    muscle-group estimate of :mod:`pipeline.knee_compression`
    from ``dynamics`` (a DynamicsResult: hip, knee and ankle moments), or without ``dynamics``
    the single-muscle estimate :func:`muscle_equivalent_axial_force` from
    ``intersegmental_axial_force`` and ``knee_flexion_moment``.
    M_add: the net knee adduction moment (RNEA, external adduction +) unless
    ``moment_source == 'joint_reaction'`` and a JointReaction table gives its frontal moment
    (``moment_source`` defaults to ``cfg.moment_source``, or to the table's own moment when it is
    given alone, without ``dynamics`` or ``knee_adduction_moment``). Everything is on the JointReaction
    time (its frames inside the analysed window) when its force is used, else on ``time``
    (``dynamics.time``). ``leg_senses``: :func:`pipeline.knee_compression.leg_coordinate_senses`;
    ``leg_columns``: :func:`pipeline.knee_compression.leg_moment_columns` (None: by their names);
    ``axial_axis``: the knee's axial direction in the tibia frame, for a JointReaction file's force.

    Example
    -------
    >>> loads = knee_loads_from_trial(time=np.array([0.0, 0.01]), intersegmental_axial_force=[700.0, 700.0],
    ...     knee_flexion_moment=[45.0, 0.0], knee_adduction_moment=[30.0, 30.0])
    >>> loads.F_axial.tolist(), loads.sources["F_axial"].split(":")[0]
    ([1700.0, 700.0], 'muscle-equivalent estimate')
    """
    cfg = cfg or ContactConfig()
    table = getattr(trial, "joint_reaction", None) if trial is not None else None
    no_net_moment = knee_adduction_moment is None and dynamics is None
    if moment_source is None and no_net_moment and table is not None:
        moment_source = "joint_reaction"  # a JointReaction table alone: its own frontal moment is all there is
    moment_source = moment_source or cfg.moment_source
    if moment_source not in ("joint_reaction", "net"):
        raise UnloaderError(f"moment_source must be 'joint_reaction' or 'net', not {moment_source!r}")
    if cfg.axial_source == "joint_reaction" and table is None:
        raise UnloaderError("contact.axial_source = 'joint_reaction' needs a JointReaction file (--joint-reaction)")
    if dynamics is not None:
        time = dynamics.time if time is None else time
        knee_adduction_moment = dynamics.kam if knee_adduction_moment is None else knee_adduction_moment
    nothing_to_estimate_from = dynamics is None and intersegmental_axial_force is None
    jr_axial = cfg.axial_source == "joint_reaction" or nothing_to_estimate_from  # a table alone: its force
    if table is not None and cfg.axial_source == "auto" and not jr_axial:
        jr_axial = _has_knee_columns(table, side, joint_name, tibia_body)
    elif table is not None and cfg.axial_source == "estimate":
        log.info("contact.axial_source = 'estimate': the JointReaction file's force is not used (archived with the results)")
    if table is not None and (jr_axial or moment_source == "joint_reaction"):
        jr = knee_loads_from_joint_reaction(table, side, joint_name, tibia_body, need_moment=moment_source == "joint_reaction",
                                            axial_axis=axial_axis)
    else:
        jr = None
    estimate = None
    if dynamics is not None and cfg.estimate == "muscle_groups":
        estimate = compression_from_dynamics(dynamics, side, cfg.compression, leg_senses, leg_columns)
    if jr is not None and jr_axial:
        loads = _loads_from_joint_reaction_force(jr, table, cfg, moment_source, time, knee_adduction_moment, dynamics, estimate)
        mine = loads.from_file if loads.from_file is not None else np.ones(loads.F_axial.shape, bool)
        reason = (implausible_joint_reaction(loads.F_axial[mine], loads.F_estimate[mine], loads.time[mine])
                  if loads.F_estimate is not None else "")
        where = f"{table.path}: " if getattr(table, "path", None) else ""
        if not reason:
            r = shape_correlation(loads.F_axial[mine], loads.F_estimate[mine]) if loads.F_estimate is not None else 1.0
            if r < MIN_SHAPE_CORRELATION:
                log.warning("%sthe JointReaction file's compressive force follows the IK + GRF estimate's course loosely "
                            "(r = %.2f over its frames; static optimisation of the shipped models gives 0.9 or more), and "
                            "no shift of its clock makes it follow well: it is used; check the optimisation's residuals", where, r)
            return loads
        if cfg.axial_source == "joint_reaction":
            log.warning("%sthe JointReaction file is used as asked (axial_source = 'joint_reaction'), but %s", where, reason)
            return loads
        log.warning("%sthe JointReaction file is set aside: %s; F_axial from the muscle-group estimate "
                    "(axial_source = 'joint_reaction' uses the file)", where, reason)
        jr = None
    if time is None or knee_adduction_moment is None:
        raise UnloaderError(
            "no JointReaction table: give the dynamics stage's result (dynamics=) or time, "
            "intersegmental_axial_force, knee_flexion_moment and knee_adduction_moment"
        )
    t = np.asarray(time, dtype=float)
    M_muscle = None
    if estimate is not None:
        forces, axial = estimate
        F_axial = forces.F_axial
        M_muscle = forces.frontal_moment if cfg.muscle_frontal_moment else None
    else:
        if dynamics is not None:
            from pipeline.dynamics import knee_axial_force

            intersegmental_axial_force = knee_axial_force(dynamics)
            knee_flexion_moment = dynamics.kfm
        if intersegmental_axial_force is None or knee_flexion_moment is None:
            raise UnloaderError("the single-muscle estimate needs intersegmental_axial_force and knee_flexion_moment")
        F_axial = muscle_equivalent_axial_force(intersegmental_axial_force, knee_flexion_moment, cfg.r_quad_m)
        axial = f"muscle-equivalent estimate: |F_inter,axial| + |M_flex|/r_quad, r_quad = {cfg.r_quad_m} m"
    M_add = np.asarray(knee_adduction_moment, dtype=float)
    sources = {"F_axial": axial, "M_add": "RNEA net knee adduction moment"}
    if jr is not None and moment_source == "joint_reaction":
        M_add = np.interp(t, jr.time, jr.M_add)
        sources["M_add"] = jr.sources["M_add"] + " (interpolated onto the dynamics time)"
        M_muscle = None  # a JointReaction moment already holds the model's muscles
    elif M_muscle is not None:
        M_add = M_add + M_muscle
        sources["M_add"] += " + the muscle groups' frontal moment (pipeline.knee_compression)"
    return KneeLoads(t, np.asarray(F_axial, dtype=float), M_add, sources, M_muscle)


def _loads_from_joint_reaction_force(jr: KneeLoads, table, cfg: ContactConfig, moment_source: str, time,
                                     knee_adduction_moment, dynamics, estimate) -> KneeLoads:
    """F_axial from a JointReaction table on the analysed frames (``time``, the dynamics') it spans,
    interpolated linearly, so that the results do not depend on the file's sampling rate; M_add
    the net moment (+ the estimate's muscle moment) there, or the table's own mx. Without
    ``time``: the table's own frames."""
    loads = jr
    if time is not None:
        t = np.asarray(time, dtype=float)
        step = float(np.median(np.diff(loads.time))) if len(loads.time) > 1 else 0.0
        spanned = (t >= loads.time[0] - 1e-9) & (t <= loads.time[-1] + 1e-9)
        if spanned.sum() < 2:
            raise UnloaderError(
                f"the JointReaction file covers {loads.time[0]:.3g}-{loads.time[-1]:.3g} s, outside the analysed "
                f"{t[0]:.3g}-{t[-1]:.3g} s", file=getattr(table, "path", None),
            )
        covered = spanned & _near_file_frames(t, loads.time, step)
        fill = estimate is not None and moment_source == "net" and not covered.all()
        _warn_if_jointreaction_is_shorter(table, loads.time, t, fill)
        if step > 0 and np.any(np.diff(loads.time) > 3 * step):
            log.warning("%sthe JointReaction file has gaps in time (steps up to %.3g s): %s",
                        f"{table.path}: " if getattr(table, "path", None) else "", float(np.max(np.diff(loads.time))),
                        "the muscle-group estimate (IK + GRF), matched to the file at their edges, fills them" if fill
                        else "interpolated across them")
        on = t if fill else t[spanned]
        F_axial = np.interp(on, loads.time, loads.F_axial)
        if fill:  # the file's force where it has frames, the IK + GRF estimate elsewhere
            F_axial = _filled(F_axial, covered, spanned, np.interp(t, np.asarray(dynamics.time, dtype=float), estimate[0].F_axial))
        loads = KneeLoads(on, F_axial, np.interp(on, loads.time, loads.M_add), dict(loads.sources),
                          from_file=covered if fill else np.ones(on.shape, bool))
        loads.sources["F_axial"] += " (interpolated onto the analysed frames)"
        if fill:
            loads.sources["F_axial"] += (f"; the muscle-group estimate outside its {jr.time[0]:.3f}-{jr.time[-1]:.3f} s")
    if moment_source == "net":
        if time is None or knee_adduction_moment is None:
            raise UnloaderError("moment_source = 'net' needs time and knee_adduction_moment")
        loads.M_add = np.interp(loads.time, np.asarray(time, dtype=float), np.asarray(knee_adduction_moment, dtype=float))
        loads.sources["M_add"] = "RNEA net knee adduction moment"
        if estimate is not None and cfg.muscle_frontal_moment:
            loads.M_muscle = np.interp(loads.time, np.asarray(dynamics.time, dtype=float), estimate[0].frontal_moment)
            loads.M_add = loads.M_add + loads.M_muscle
            loads.sources["M_add"] += " + the muscle-group estimate's frontal moment"
    if estimate is not None:  # the IK + GRF answer, for comparison
        loads.F_estimate = np.interp(loads.time, np.asarray(dynamics.time, dtype=float), estimate[0].F_axial)
    return loads


def _filled(F_file, covered, spanned, F_estimate) -> np.ndarray:
    """``F_file`` where ``covered``, else the estimate: beyond the file's ends as it is, inside a gap
    of the file shifted by the file-minus-estimate difference at the gap's two edges (linear across
    it), so that the file's level carries through the gap without a step at its seams.

    Example
    -------
    >>> covered = np.array([True, True, False, False, True]); est = np.array([10.0, 10, 10, 10, 10])
    >>> np.round(_filled(np.array([7.0, 7, 0, 0, 9]), covered, np.ones(5, bool), est), 3).tolist()
    [7.0, 7.0, 7.667, 8.333, 9.0]
    """
    F = np.where(covered, F_file, F_estimate)
    gap = spanned & ~covered
    if gap.any() and covered.any():
        index = np.arange(F.size)
        offset = np.interp(index, index[covered], (F_file - F_estimate)[covered])
        F = np.where(gap, F_estimate + offset, F)
    return F


def _near_file_frames(time, file_time, step: float) -> np.ndarray:
    """Frames at ``time`` (s) within 1.5 of the file's median ``step`` of one of its frames: the file
    speaks for them; farther ones lie in a gap (rows left out where its optimisation failed)."""
    file_time = np.asarray(file_time, dtype=float)
    if file_time.size < 2 or step <= 0:
        return np.ones(np.shape(time), bool)
    i = np.clip(np.searchsorted(file_time, time), 1, file_time.size - 1)
    nearest = np.minimum(np.abs(time - file_time[i - 1]), np.abs(file_time[i] - time))
    return nearest <= 1.5 * step + 1e-9


IMPLAUSIBLE_JR_RATIO = 2.5  # JointReaction peak / estimate peak: SO of generic models runs 1.0-1.3x (subject01 1.11, Gait2392 1.05)
MIN_SHAPE_CORRELATION = 0.3  # JointReaction vs estimate over the same frames: SO files give 0.96-0.97 (subject01, Gait2392)
MIN_FRAMES_FOR_SHAPE = 10
CLOCK_MAX_SHIFT_S = 0.5  # s: the shifts of a JointReaction file's clock looked at (under half a stride)
CLOCK_MIN_SHIFT_S = 0.06  # s: a best shift this large or more means another clock (OpenSim SO files: 0.034 s at most)
CLOCK_R = 0.9  # r of the force with the estimate at that shift: a clear match ...
CLOCK_GAIN = 0.15  # ... and this much better than as it stands (Gait2392's file 0.1 s late: 0.78 -> 0.98; DM's
# own poor optimisation, on its clock: 0.64 -> 0.82 at 0.23 s, kept)
IMPLAUSIBLY_LOW_JR_RATIO = 0.4  # below it, a file in body weights or kN, or without the muscles: in vivo is ~0.6-0.8x the estimate


def shape_correlation(jr_force, estimate_force) -> float:
    """Pearson r of a JointReaction force and the estimate on the same frames (1 when too few or flat)."""
    jr, est = np.asarray(jr_force, dtype=float), np.asarray(estimate_force, dtype=float)
    if jr.size < MIN_FRAMES_FOR_SHAPE or np.std(jr) == 0 or np.std(est) == 0:
        return 1.0
    return float(np.corrcoef(jr, est)[0, 1])


def implausible_joint_reaction(jr_force, estimate_force, time=None) -> str:
    """Why a JointReaction file's compressive force cannot be the knee's (empty when it can).

    Static optimisation's JointReaction runs at most ~30 % above the muscle-group estimate on the
    shipped trials (subject01 4.39 vs 4.07 BW, Gait2392 4.26 vs 4.07); a file made without the
    optimisation's muscle forces (OpenSim then applies the muscles' default states) peaks at tens
    of body weights. A peak more than 2.5 times the estimate's is implausible, and so is one below
    0.4 times it: the load of the bones and muscles is at least the estimate's ~60 % that
    instrumented implants measure (2.2-2.6 BW against 3-4 BW), and a file divided by the body
    weight or written in kN peaks at a thousandth. A force whose course does not follow the
    estimate's is on another clock when, with its frames' ``time`` (s), it follows it best moved by
    0.06 s or more (r ≥ 0.9 there and 0.15 above its r as it stands; OpenSim's SO files of the shipped
    and red-team models: best within 0.034 s, DM's poor one 0.82 at 0.23 s), and of another trial or leg when it runs against it
    (r < 0); one that follows it loosely (r < 0.3; SO files give 0.96-0.97) on the trial's clock is
    a poor optimisation but the user's own (the caller warns).

    Example
    -------
    >>> implausible_joint_reaction([3000.0], [2800.0])
    ''
    >>> implausible_joint_reaction([30000.0], [2800.0])
    "its compressive peak is 10.7 times the IK + GRF estimate (30000 N against 2800 N): made without the static optimisation's muscle forces (forces_file)?"
    >>> implausible_joint_reaction([3.9], [2800.0])
    'its compressive peak is 0.0014 times the IK + GRF estimate (3.9 N against 2800 N): a file in body weights or kN, or a failed optimisation?'
    """
    jr_peak, est_peak = float(np.nanmax(jr_force)), float(np.nanmax(estimate_force))
    if float(np.nanmedian(jr_force)) < 0:
        return (f"its axial force is mostly tensile (median {float(np.nanmedian(jr_force)):.0f} N, -fy on the tibia): "
                f"the sign flipped, or the femur's load read as the tibia's?")
    if est_peak > 0 and jr_peak > IMPLAUSIBLE_JR_RATIO * est_peak:
        return (f"its compressive peak is {jr_peak / est_peak:.1f} times the IK + GRF estimate "
                f"({jr_peak:.0f} N against {est_peak:.0f} N): made without the static optimisation's muscle forces "
                f"(forces_file)?")
    if est_peak > 0 and jr_peak < IMPLAUSIBLY_LOW_JR_RATIO * est_peak:
        return (f"its compressive peak is {jr_peak / est_peak:.2g} times the IK + GRF estimate "
                f"({jr_peak:.2g} N against {est_peak:.0f} N): a file in body weights or kN, or a failed optimisation?")
    r = shape_correlation(jr_force, estimate_force)
    if time is not None and len(time) >= MIN_FRAMES_FOR_SHAPE and r < 1.0:
        from pipeline.compare import best_lag

        shift, moved, _ = best_lag(time, estimate_force, jr_force, CLOCK_MAX_SHIFT_S)
        if moved >= CLOCK_R and abs(shift) >= CLOCK_MIN_SHIFT_S and moved - r >= CLOCK_GAIN:
            return (f"its compressive force follows the IK + GRF estimate's course best {abs(shift):.3f} s apart (r = "
                    f"{moved:.2f} there, {r:.2f} as it stands): on another clock than the kinematics?")
    if r >= MIN_SHAPE_CORRELATION:
        return ""
    if r < 0:
        return (f"its compressive force runs against the IK + GRF estimate's course (r = {r:.2f}; static optimisation "
                f"gives 0.9 or more): of another trial or leg?")
    return ""


# --------------------------------------------------------------------------- penetration dynamics


def _integrate_axial(t, f, cfg: ContactConfig, h_s1, max_step: float) -> np.ndarray:
    """δ on one loaded interval: ``m δ̈ = F_load(t) − F_contact(δ, δ̇)`` from rest at the quasi-static depth."""
    m = cfg.femur_mass_kg

    def rhs(tt, y):
        f_load = np.interp(tt, t, f)
        return [y[1], (f_load - float(contact_force(y[0], y[1], cfg, h_s1))) / m]

    y0 = [float(penetration_from_force(f[0], cfg, h_s1)), 0.0]
    from scipy.integrate import solve_ivp  # lazy: only the dynamic contact path

    sol = solve_ivp(rhs, (t[0], t[-1]), y0, t_eval=t, max_step=max_step, rtol=1e-8, atol=1e-12)
    if not sol.success:  # pragma: no cover - a bug, not user input
        raise RuntimeError(f"penetration dynamics failed: {sol.message}")
    return sol.y[0]


def penetration_dynamic(time, load, cfg: ContactConfig, h_s1: float | None = None, max_step: float = 5e-4) -> np.ndarray:
    """δ(t), m, from the femur's axial forward dynamics ``m δ̈ = F_load(t) − F_contact(δ, δ̇)``.

    The load (N, sampled at ``time`` s) is interpolated linearly; scipy ``solve_ivp`` (RK45,
    ``max_step`` s, well below the contact's ~150 Hz natural period). Each interval with a
    positive load starts from rest at its quasi-static depth; where the distribution gives the
    compartment no load (condylar lift-off) δ = 0, as in the quasi-static inverse: the
    single-compartment model cannot say how far the condyle lifts (the other compartment holds
    the femur).

    Example
    -------
    >>> cfg = ContactConfig()
    >>> t = np.linspace(0.0, 0.2, 21)
    >>> d = penetration_dynamic(t, np.full(21, 1000.0), cfg)
    >>> bool(np.allclose(d, penetration_from_force(1000.0, cfg), rtol=1e-3))
    True
    """
    t = np.asarray(time, dtype=float)
    f = np.asarray(load, dtype=float)
    delta = np.zeros_like(f)
    loaded = f > 0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], loaded.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):
        if stop - start == 1:
            delta[start] = penetration_from_force(f[start], cfg, h_s1)
        else:
            delta[start:stop] = _integrate_axial(t[start:stop], f[start:stop], cfg, h_s1, max_step)
    return delta


# --------------------------------------------------------------------------- stage


@dataclass
class ContactResult:
    """Contact-stage output, per frame (SI). Bone contact: δ beyond the compartment's cartilage layer."""

    time: np.ndarray = quantity("s", "time stamps")
    F_axial: np.ndarray = quantity("N", "compressive")
    M_add: np.ndarray = quantity(
        "N·m", "frontal moment the condyles and collateral tissue carry (+ loads medial): net knee adduction moment + M_muscle"
    )
    r_MA: np.ndarray = quantity("m", "medial contact arm about the knee reference point")
    r_LA: np.ndarray = quantity("m", "lateral contact arm about the knee reference point")
    MCF: np.ndarray = quantity("N", "medial contact force")
    LCF: np.ndarray = quantity("N", "lateral contact force")
    delta_M: np.ndarray = quantity("m", "medial penetration depth")
    delta_L: np.ndarray = quantity("m", "lateral penetration depth")
    delta_H: np.ndarray = quantity("m", "healthy knee under MCF")
    bone_contact_medial: np.ndarray = quantity("", "flag per frame")
    bone_contact_lateral: np.ndarray = quantity("", "flag per frame")
    tissue_force: np.ndarray = quantity(
        "N", "collateral soft-tissue tension at condylar lift-off (+ lateral structures, − medial); 0 otherwise"
    )
    tissue_moment: np.ndarray = quantity(
        "N·m", "frontal moment carried by that tissue (+ like M_add): MCF r_MA − LCF r_LA + tissue_moment = M_add"
    )
    M_muscle: np.ndarray | None = quantity(
        "N·m", "frontal moment of the knee-crossing muscles' pull (+ loads medial), included in M_add", default=None
    )
    F_estimate: np.ndarray | None = quantity(
        "N", "the IK + GRF muscle-group estimate of F_axial, kept for comparison when F_axial is a JointReaction file's",
        default=None,
    )
    sources: dict[str, str] = field(default_factory=dict)
    config: ContactConfig = field(default_factory=ContactConfig)

    @property
    def lift_off_medial(self) -> np.ndarray:
        return (self.MCF <= 0) & (self.F_axial > 0)

    @property
    def lift_off_lateral(self) -> np.ndarray:
        return (self.LCF <= 0) & (self.F_axial > 0)


def contact_stage(
    time,
    F_axial,
    M_add,
    cfg: ContactConfig | None = None,
    *,
    r_MA=None,
    r_LA=None,
    M_muscle=None,
    F_estimate=None,
    sources: dict[str, str] | None = None,
) -> ContactResult:
    """Contact stage: distribute the knee load and find the penetration depths per compartment.

    ``F_axial`` N (compressive), ``M_add`` N·m (+ loads medial) on ``time`` s. Arms: given
    per frame (``cfg.arms == 'mesh'``: from the model's meshes by
    :func:`pipeline.contact_arms.mesh_contact_arms`, whose ``ContactArms.contact_inputs(time)``
    gives ``r_MA``, ``r_LA`` and ``sources``) or the fixed intercondylar split. Medial uses the
    OA layer ``h_s1``, lateral its own layer ``cfg.h_lateral``; δ_H is the healthy medial depth
    under MCF (Eq. 8). ``M_muscle`` N·m, the part of ``M_add`` the muscles' pull makes
    (:class:`KneeLoads`), is recorded (zeros when not given).

    Example
    -------
    >>> res = contact_stage([0.0, 0.1], [2000.0, 2000.0], [10.0, -10.0])
    >>> res.MCF.tolist(), res.LCF.tolist()
    ([1250.0, 750.0], [750.0, 1250.0])
    """
    cfg = cfg or ContactConfig()
    t = np.asarray(time, dtype=float)
    F = np.asarray(F_axial, dtype=float)
    M = np.asarray(M_add, dtype=float)
    if F.shape != t.shape or M.shape != t.shape:
        raise UnloaderError(f"F_axial {F.shape} and M_add {M.shape} must match time {t.shape}")
    if cfg.arms == "mesh":
        if r_MA is None or r_LA is None:
            raise UnloaderError(
                "contact.arms = 'mesh' needs per-frame r_MA and r_LA: "
                "pipeline.contact_arms.mesh_arms_for_dynamics(kmodel, dynamics).contact_inputs(time)"
            )
    r_m = np.broadcast_to(np.asarray(cfg.r_MA if r_MA is None else r_MA, dtype=float), t.shape).copy()
    r_l = np.broadcast_to(np.asarray(cfg.r_LA if r_LA is None else r_LA, dtype=float), t.shape).copy()
    balance = frontal_balance(F, M, r_m, r_l)
    mcf, lcf = balance.medial, balance.lateral
    if cfg.penetration == "dynamic":
        d_m = penetration_dynamic(t, mcf, cfg, cfg.h_s1)
        d_l = penetration_dynamic(t, lcf, cfg, cfg.h_lateral)
    else:
        d_m = penetration_from_force(mcf, cfg, cfg.h_s1)
        d_l = penetration_from_force(lcf, cfg, cfg.h_lateral)
    all_sources = {"arms": "fixed intercondylar split" if r_MA is None else "per-frame arms", "penetration": cfg.penetration}
    all_sources.update(sources or {})
    return ContactResult(
        time=t,
        F_axial=F,
        M_add=M,
        r_MA=r_m,
        r_LA=r_l,
        MCF=mcf,
        LCF=lcf,
        delta_M=d_m,
        delta_L=d_l,
        delta_H=healthy_penetration(mcf, cfg),
        bone_contact_medial=d_m > cfg.h_s1,
        bone_contact_lateral=d_l > cfg.h_lateral,
        tissue_force=balance.tissue_force,
        tissue_moment=balance.tissue_moment,
        M_muscle=np.zeros_like(t) if M_muscle is None else np.broadcast_to(np.asarray(M_muscle, dtype=float), t.shape).copy(),
        F_estimate=None if F_estimate is None else np.broadcast_to(np.asarray(F_estimate, dtype=float), t.shape).copy(),
        sources=all_sources,
        config=cfg,
    )
