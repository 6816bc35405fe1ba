"""Compressive tibiofemoral force from the leg's joint moments: a muscle-group estimate (IK + GRF only).

Physics. The knee's compressive force is the net (intersegmental) axial force plus the
axial pull of every muscle that crosses the knee (muscles run roughly along the tibia, so
their full force is counted, as in Schipplein & Andriacchi 1991 and Winby et al. 2009). The
muscle forces are found from the inverse-dynamics (RNEA) moments of the whole leg, one muscle
group at a time, biarticular groups first because a moment at the hip or ankle reveals them:

1. **Gastrocnemius** — its share ``gastroc_share`` of the internal plantarflexor moment
   ``M_pf`` over the Achilles-tendon arm: ``F_gas = s_gas max(M_pf, 0)/r_ach``. It crosses the
   knee and flexes it with arm ``r_gas_knee``: this is what makes the second (late-stance) peak,
   which the knee flexion moment alone does not reveal.
2. **Hamstrings** — their part of the internal hip extensor moment ``M_he``, found as static
   optimisation finds it (minimal sum of squared muscle stresses, Crowninshield & Brand 1981 —
   OpenSim's criterion with forces ∝ cross-section): they share ``M_he`` with the uniarticular
   hip extensors (gluteus maximus, adductor magnus: arm ``a_g``, cross-section ``A_g``), and
   their knee flexion (arm ``b_h``) must be balanced by a uniarticular knee muscle ``k`` (the
   vasti, arm ``r_pt``, when the knee needs extension; the short-head biceps, arm ``r_ham_knee``,
   when it needs flexion). Minimising ``(F_h/A_h)² + (F_g/A_g)² + (F_k/A_k)²`` with both moments
   balanced gives, in closed form (:func:`hamstring_force`),
   ``F_h = (a_h M_he/(a_g A_g)² − b_h M_k/(r_k A_k)²) / (1/A_h² + (a_h/(a_g A_g))² + (b_h/(r_k A_k))²)``
   in ``[0, M_he/a_h]``, with ``M_k`` the knee's internal extensor moment once the gastrocnemius
   is counted. So while the knee needs extension (loading response) the hamstrings, antagonists
   there, take less of the hip extension — as static optimisation gives it to gluteus maximus —
   and while it needs flexion they take more. ``hamstring_rule = "share"`` keeps a fixed share
   ``F_ham = s_ham max(M_he, 0)/r_ham_hip`` instead.
3. **Rectus femoris** — its share of the internal hip flexor moment: ``F_rf = s_rf max(M_hf, 0)/r_rf_hip``;
   it extends the knee through the patellar tendon (arm ``r_pt``).
4. **Knee balance** — the uniarticular muscles supply what the biarticular ones leave of the
   internal knee extensor moment ``M_ke``: residual ``R = M_ke − (F_rf r_pt − F_ham r_ham_knee − F_gas r_gas_knee)``;
   vasti ``F_vas = max(R, 0)/r_pt``, short-head biceps (with the other flexors) ``max(−R, 0)/r_ham_knee``.
5. **Co-contraction** — antagonists add a moment ``c |M_ke|`` each way (extensors and flexors),
   i.e. ``c |M_ke| (1/r_pt + 1/r_ham_knee)`` of extra compression. Inverse-dynamics-based
   estimates (and static optimisation) predict none; EMG shows some. Default ``c = 0``.
6. **Iliotibial band** — the tract of the tensor fasciae latae and of most of gluteus maximus,
   whose superior part abducts the hip: its share of the internal hip abductor moment over the
   abductors' arm, ``F_itb = s_itb max(−M_hadd, 0)/r_itb_hip``. It crosses the knee on the
   lateral side (Gerdy's tubercle), compressing it and holding the lateral side closed: it keeps
   the lateral compartment loaded through single support, as instrumented implants measure.

**Frontal plane.** Each muscle pulls the tibia towards the femur at its own mediolateral
place ``y`` (m, + medial) where it crosses the joint line, so besides compressing the knee it
puts ``F y`` of frontal moment on the condyles (+ loads the medial compartment, like M_add):
``M_muscle = Σ F_i y_i``. The condyles (and, at lift-off, the collateral tissue) carry the net
external adduction moment plus this: ``M_add = KAM + M_muscle`` (Schipplein & Andriacchi 1991;
Winby et al. 2009, J Biomech 42:2294, who take every muscle's moment about each contact point).
The places are the Gait2392 muscle paths' points at the joint line (Delp et al. 1990), with
each group's heads weighted by cross-section (Ward et al. 2009): the quadriceps' pull through
the patellar tendon 5 mm lateral, gastrocnemius medial head 24.5 mm medial, lateral head 27 mm
lateral, semimembranosus/semitendinosus 20 mm medial, biceps femoris 30 mm lateral, iliotibial
band 30 mm lateral; the residual knee-flexion demand (step 4) is shared by all knee flexors by
cross-section, 3.4 mm medial.

Sign conventions (SI: N, N·m): ``M_ke`` is the dynamics stage's ``kfm`` (+ = internal
extensor moment); the hip flexion, hip adduction and ankle coordinates are found in the
model's tree (:func:`leg_coordinates`: the hip above the knee's thigh, the ankle below its
shank, each coordinate by its rotation axis), whatever they are called, and their generalized
forces taken from those ID columns (``hip_flexion_r_moment``, JAM's ``hip_flex_r_moment``,
``hip_flexion_left_moment``, ...; without the model, by the OpenSim names ``hip_flex*_<s>``,
``hip_add*_<s>``, ``ankle_angle*_<s>``/``ankle_flex*_<s>``), + = hip flexor, + = hip adductor,
+ = ankle dorsiflexor, as in Gait2354/2392 and Rajagopal models on both legs; a model that
turns a coordinate the other way (JAM's lenhart2015 and DM: ``hip_add_l`` + abducts) is read
with the sense its own kinematics give (:func:`leg_coordinate_senses`). A model without a hip
adduction coordinate (a planar model) gets no iliotibial-band force. The intersegmental axial
force is ``−fy`` of the femur's force on the tibia in the tibia frame (Y proximal), so swing-phase
distraction counts negative.

Parameters and their literature sources are the :class:`CompressionConfig` fields; the
evidence that chose them is in docs/compressive_force.md.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.params import param

log = logging.getLogger(__name__)

MAX_MUSCLE_OFFSET_M = 0.08  # m: a muscle crossing the knee lies within a knee's half-width of its centre


@dataclass(frozen=True)
class CompressionConfig:
    """Moment arms (m) and shares of the muscle-group estimate, each with its source.

    Example
    -------
    >>> cfg = CompressionConfig()
    >>> cfg.r_pt_m, cfg.gastroc_share
    (0.045, 0.35)
    """

    r_pt_m: float = param(
        0.045, "m", "knee extensor (patellar-tendon) moment arm about the tibiofemoral contact",
        "Herzog & Read 1993 J Anat 182:213 (quadriceps 4-5 cm over 0-60° flexion); Schipplein & Andriacchi 1991",
    )
    r_ham_knee_m: float = param(
        0.030, "m", "hamstrings' knee flexion moment arm",
        "Herzog & Read 1993; Buford et al. 1997 IEEE TRE 5:367 (hamstrings 2-4 cm in 0-60° flexion)",
    )
    r_ham_hip_m: float = param(
        0.065, "m", "hamstrings' hip extension moment arm", "Németh & Ohlsén 1985 J Biomech 18:129 (5.5-7.5 cm)",
    )
    hamstring_rule: str = param(
        "minimal_stress", "", "how the hamstrings' force is found from the hip extensor and knee moments: "
        "'minimal_stress' (static optimisation's criterion on the hip extensors and the uniarticular knee "
        "muscles, closed form: hamstring_force) or 'share' (hamstring_share of the hip extensor moment, "
        "whatever the knee needs)",
        "Crowninshield & Brand 1981 J Biomech 14:793 (minimal sum of squared stresses); evidence: "
        "docs/compressive_force.md 'The hamstrings at loading response'",
    )
    hamstring_share: float = param(
        0.5, "", "hamstrings' share of the internal hip extensor moment (hamstring_rule = 'share')",
        "Ward et al. 2009 Clin Orthop 467:1074 PCSA: hamstrings 34.6 cm² of 89 cm² with gluteus maximus "
        "and adductor magnus; with their larger extension arm ≈ 0.5",
    )
    r_hip_extensors_m: float = param(
        0.050, "m", "uniarticular hip extensors' (gluteus maximus, adductor magnus) hip extension moment arm",
        "Gait2392 paths (Delp et al. 1990) at 20° hip flexion, weighted by maximum force and the two by "
        "cross-section: gluteus maximus 57.6 mm, adductor magnus 40.3 mm",
    )
    pcsa_hamstrings_m2: float = param(
        34.6e-4, "m²", "biarticular hamstrings' cross-section",
        "Ward et al. 2009 PCSA: semimembranosus 18.4, semitendinosus 4.8, biceps femoris long head 11.3 cm²",
    )
    pcsa_hip_extensors_m2: float = param(
        54.4e-4, "m²", "uniarticular hip extensors' cross-section (gluteus maximus, adductor magnus)",
        "Ward et al. 2009 PCSA (89 cm² of hip extensors with the hamstrings' 34.6)",
    )
    pcsa_vasti_m2: float = param(
        72.4e-4, "m²", "vasti's cross-section", "Ward et al. 2009 PCSA: lateralis 35.1, medialis 20.6, intermedius 16.7 cm²",
    )
    pcsa_knee_flexors_m2: float = param(
        5.1e-4, "m²", "uniarticular knee flexors' cross-section (short-head biceps femoris)", "Ward et al. 2009 PCSA",
    )
    r_rf_hip_m: float = param(
        0.045, "m", "rectus femoris' hip flexion moment arm", "Németh & Ohlsén 1985; Arnold et al. 2000 (3.5-5 cm)",
    )
    rectus_share: float = param(
        0.3, "", "rectus femoris' share of the internal hip flexor moment",
        "Ward et al. 2009 PCSA: rectus femoris 13.5 cm² of ≈ 45 cm² with iliacus and psoas",
    )
    r_achilles_m: float = param(
        0.050, "m", "Achilles-tendon (plantarflexor) moment arm", "Maganaris et al. 1998 J Physiol 510:977 (≈ 5 cm in walking ankle angles)",
    )
    gastroc_share: float = param(
        0.35, "", "gastrocnemius' share of the internal plantarflexor moment",
        "Ward et al. 2009 PCSA: medial + lateral gastrocnemius 30.8 cm² of 82.6 cm² triceps surae (37 %); "
        "the other plantarflexors' small arms leave the triceps most of the moment",
    )
    r_gas_knee_m: float = param(
        0.020, "m", "gastrocnemius' knee flexion moment arm", "Buford et al. 1997; Spoor et al. 1990 (1.5-2.5 cm near extension)",
    )
    cocontraction: float = param(
        0.0, "", "antagonist co-contraction: extra moment, as a fraction of |M_ke|, produced by both knee "
        "extensors and flexors", "0 = minimal-effort (as static optimisation); EMG co-contraction indices in "
        "healthy gait are 0.1-0.3 (e.g. Hubley-Kozey et al. 2009), larger in knee OA",
    )

    itb_share: float = param(
        0.178, "", "the iliotibial band's share of the internal hip abductor moment",
        "the tract takes the tensor fasciae latae and three quarters of gluteus maximus, its superior "
        "(abducting) part among them (Gray's Anatomy, Standring 2016; Stecco et al. 2013); with Gait2392's "
        "(Delp et al. 1990) maximum isometric forces: (tfl 233 N + 0.75 x glut_max1 573 N) of 3729 N with "
        "gluteus medius, minimus and glut_max1",
    )
    r_itb_hip_m: float = param(
        0.040, "m", "hip abduction moment arm of the muscles pulling on the iliotibial band",
        "Dostal & Andrews 1981; Arnold et al. 2000 (gluteus medius, TFL and superior gluteus maximus 3-5 cm)",
    )
    y_patellar_tendon_m: float = param(
        -0.005, "m", "mediolateral place of the quadriceps' pull (+ medial) at the joint line",
        "Gait2392 quadriceps paths over the femoral condyles weighted by maximum force: 5.2 mm "
        "lateral; tibial tuberosity lateral of the joint centre (Q angle)",
    )
    gastroc_medial_fraction: float = param(
        0.685, "", "medial head's share of the gastrocnemius force",
        "Ward et al. 2009 PCSA: medial 21.1 cm², lateral 9.7 cm²",
    )
    y_gas_medial_m: float = param(
        0.0245, "m", "medial gastrocnemius head's place (+ medial)", "Gait2392 med_gas_r origin on the medial condyle (z −0.0235 to −0.0258)",
    )
    y_gas_lateral_m: float = param(
        -0.027, "m", "lateral gastrocnemius head's place (+ medial)", "Gait2392 lat_gas_r origin on the lateral condyle (z +0.0272 to +0.0274)",
    )
    hamstring_medial_fraction: float = param(
        0.67, "", "semimembranosus and semitendinosus' share of the hamstrings' force",
        "Ward et al. 2009 PCSA: semimembranosus 18.4, semitendinosus 4.8, biceps femoris long head 11.3 cm²",
    )
    y_ham_medial_m: float = param(
        0.020, "m", "medial hamstrings' place (+ medial)", "Gait2392 semimem_r/semiten_r tibial points (z −0.019 to −0.023)",
    )
    y_ham_lateral_m: float = param(
        -0.030, "m", "biceps femoris' place (+ medial)",
        "Gait2392 bifemlh_r/bifemsh_r fibular-head points (z +0.029 to +0.034)",
    )
    y_knee_flexors_m: float = param(
        0.0034, "m", "place (+ medial) of the residual knee-flexion demand (step 4), shared by every knee "
        "flexor by cross-section", "Ward et al. 2009 PCSA (semimembranosus 18.4, semitendinosus 4.8, biceps "
        "long head 11.3, short head 5.1, gastrocnemius medial 21.1, lateral 9.7 cm²) at the Gait2392 places above",
    )
    y_itb_m: float = param(
        -0.030, "m", "iliotibial band's place (+ medial)", "Gait2392 tfl_r insertion at Gerdy's tubercle (z +0.0297)",
    )

    def __post_init__(self):
        if self.hamstring_rule not in ("minimal_stress", "share"):
            raise UnloaderError(f"contact.compression.hamstring_rule must be 'minimal_stress' or 'share', not {self.hamstring_rule!r}")
        for name in ("r_pt_m", "r_ham_knee_m", "r_ham_hip_m", "r_rf_hip_m", "r_achilles_m", "r_gas_knee_m", "r_itb_hip_m",
                     "r_hip_extensors_m", "pcsa_hamstrings_m2", "pcsa_hip_extensors_m2", "pcsa_vasti_m2", "pcsa_knee_flexors_m2"):
            if not getattr(self, name) > 0:
                raise UnloaderError(f"contact.compression.{name} must be positive, not {getattr(self, name)}")
        for name in ("hamstring_share", "rectus_share", "gastroc_share", "itb_share", "gastroc_medial_fraction", "hamstring_medial_fraction"):
            if not 0 <= getattr(self, name) <= 1:
                raise UnloaderError(f"contact.compression.{name} must be in [0, 1], not {getattr(self, name)}")
        if not self.cocontraction >= 0:
            raise UnloaderError(f"contact.compression.cocontraction must be >= 0, not {self.cocontraction}")
        for name in ("y_patellar_tendon_m", "y_gas_medial_m", "y_gas_lateral_m", "y_ham_medial_m", "y_ham_lateral_m", "y_knee_flexors_m", "y_itb_m"):
            if not abs(getattr(self, name)) <= MAX_MUSCLE_OFFSET_M:
                raise UnloaderError(
                    f"contact.compression.{name} must be within ±{MAX_MUSCLE_OFFSET_M} m of the knee centre, not {getattr(self, name)}"
                )
        for name in ("y_gas_medial_m", "y_ham_medial_m"):  # + medial: a sign slip would swap the compartments
            if getattr(self, name) < 0:
                raise UnloaderError(f"contact.compression.{name} is a medial place (+ medial): it must be >= 0, not {getattr(self, name)}")
        for name in ("y_gas_lateral_m", "y_ham_lateral_m", "y_itb_m"):
            if getattr(self, name) > 0:
                raise UnloaderError(f"contact.compression.{name} is a lateral place (+ medial): it must be <= 0, not {getattr(self, name)}")

    @property
    def y_gastrocnemius_m(self) -> float:
        """The gastrocnemius' resultant place, m (+ medial): its heads weighted by force share."""
        f = self.gastroc_medial_fraction
        return f * self.y_gas_medial_m + (1.0 - f) * self.y_gas_lateral_m

    @property
    def y_hamstrings_m(self) -> float:
        """The biarticular hamstrings' resultant place, m (+ medial)."""
        f = self.hamstring_medial_fraction
        return f * self.y_ham_medial_m + (1.0 - f) * self.y_ham_lateral_m


@dataclass
class MuscleGroupForces:
    """Knee-crossing muscle-group forces (N, per frame), the compression and the frontal moment they make."""

    F_axial: np.ndarray  # N, compressive tibiofemoral force
    intersegmental: np.ndarray  # N, net axial force (compressive +)
    gastrocnemius: np.ndarray
    hamstrings: np.ndarray
    rectus_femoris: np.ndarray
    vasti: np.ndarray
    knee_flexors: np.ndarray  # uniarticular flexors (short-head biceps, ...)
    cocontraction: np.ndarray
    iliotibial_band: np.ndarray
    frontal_moment: np.ndarray  # N·m, Σ F y: + loads the medial compartment (like M_add)


def hamstring_force(M_hip_ext, M_knee_ext, cfg: CompressionConfig | None = None) -> np.ndarray:
    """The hamstrings' force, N, by minimal squared stress on the hip extensors and the knee (module docstring, step 2).

    ``M_hip_ext`` N·m, the internal hip extensor moment; ``M_knee_ext`` N·m, the internal knee
    extensor moment the knee's muscles must supply besides the hamstrings (the gastrocnemius'
    flexion counted). The cost ``(F_h/A_h)² + (F_g/A_g)² + (F_k/A_k)²`` is convex in ``F_h`` (the
    knee-only muscle ``k`` is the vasti or the short head as the knee needs): the minimiser is
    the stationary point of the branch that holds, else the kink (no knee-only muscle), clipped
    to ``[0, M_he/a_h]`` (no pushing hip extensor).

    Example
    -------
    >>> cfg = CompressionConfig()
    >>> [round(float(hamstring_force(60.0, m, cfg))) for m in (40.0, 0.0, -40.0)]  # knee extensor, none, flexor (923 = all of it)
    [278, 354, 923]
    >>> round(float(hamstring_force(60.0, 40.0, replace(cfg, hamstring_rule="share"))))  # 0.5 x 60 / 0.065
    462
    """
    cfg = cfg or CompressionConfig()
    m_he = np.maximum(np.asarray(M_hip_ext, dtype=float), 0.0)
    m_k = np.asarray(M_knee_ext, dtype=float)
    a_h, b_h = cfg.r_ham_hip_m, cfg.r_ham_knee_m
    if cfg.hamstring_rule == "share":
        return cfg.hamstring_share * m_he / a_h + 0.0 * m_k
    hip = a_h / (cfg.r_hip_extensors_m * cfg.pcsa_hip_extensors_m2) ** 2
    base = 1.0 / cfg.pcsa_hamstrings_m2**2 + a_h * hip
    # knee-only muscle: vasti (extension, arm r_pt) or the short head (flexion, arm r_ham_knee)
    w_ext = 1.0 / (cfg.r_pt_m * cfg.pcsa_vasti_m2) ** 2
    w_flex = 1.0 / (cfg.r_ham_knee_m * cfg.pcsa_knee_flexors_m2) ** 2
    with_vasti = (hip * m_he - b_h * w_ext * m_k) / (base + b_h**2 * w_ext)
    with_flexors = (hip * m_he - b_h * w_flex * m_k) / (base + b_h**2 * w_flex)
    kink = np.maximum(-m_k, 0.0) / b_h  # the hamstrings alone balance the knee
    force = np.where(with_vasti >= kink, with_vasti, np.where(with_flexors <= kink, with_flexors, kink))
    return np.clip(force, 0.0, m_he / a_h)


def muscle_group_forces(
    intersegmental_axial, M_knee_ext, M_hip_flex, M_ankle_dorsi, cfg: CompressionConfig | None = None, M_hip_add=0.0,
) -> MuscleGroupForces:
    """The muscle-group estimate of the compressive knee force, N, and its frontal moment, N·m (module docstring).

    ``intersegmental_axial`` N (compressive +), internal moments N·m: ``M_knee_ext`` (+ extensor),
    ``M_hip_flex`` (+ flexor), ``M_ankle_dorsi`` (+ dorsiflexor), ``M_hip_add`` (+ adductor).
    Per-frame arrays or scalars. Co-contraction pairs an extensor pull at the patellar tendon
    with a flexor pull shared like the hamstrings.

    Example
    -------
    >>> f = muscle_group_forces(700.0, 0.0, 0.0, -100.0)  # push-off: plantarflexor 100 N·m, knee balanced
    >>> round(float(f.gastrocnemius)), round(float(f.knee_flexors)), round(float(f.vasti))
    (700, 0, 311)
    >>> round(float(f.F_axial))  # 700 + 700 (gastrocnemius) + 311 (vasti balance its 14 N·m of knee flexion)
    1711
    >>> round(float(f.frontal_moment), 2)  # 700 N at 8.3 mm medial, 311 N at 5 mm lateral
    4.24
    """
    cfg = cfg or CompressionConfig()
    f_inter = np.asarray(intersegmental_axial, dtype=float)
    m_ke = np.asarray(M_knee_ext, dtype=float)
    m_hf = np.asarray(M_hip_flex, dtype=float)
    m_pf = -np.asarray(M_ankle_dorsi, dtype=float)
    m_habd = -np.asarray(M_hip_add, dtype=float)
    gas = cfg.gastroc_share * np.maximum(m_pf, 0.0) / cfg.r_achilles_m
    ham = hamstring_force(-m_hf, m_ke + gas * cfg.r_gas_knee_m, cfg)
    rf = cfg.rectus_share * np.maximum(m_hf, 0.0) / cfg.r_rf_hip_m
    itb = cfg.itb_share * np.maximum(m_habd, 0.0) / cfg.r_itb_hip_m
    biarticular_moment = rf * cfg.r_pt_m - ham * cfg.r_ham_knee_m - gas * cfg.r_gas_knee_m
    residual = m_ke - biarticular_moment
    vasti = np.maximum(residual, 0.0) / cfg.r_pt_m
    flexors = np.maximum(-residual, 0.0) / cfg.r_ham_knee_m
    co_ext = cfg.cocontraction * np.abs(m_ke) / cfg.r_pt_m
    co_flex = cfg.cocontraction * np.abs(m_ke) / cfg.r_ham_knee_m
    total = f_inter + gas + ham + rf + vasti + flexors + co_ext + co_flex + itb
    frontal = (
        (rf + vasti + co_ext) * cfg.y_patellar_tendon_m
        + gas * cfg.y_gastrocnemius_m
        + (ham + co_flex) * cfg.y_hamstrings_m
        + flexors * cfg.y_knee_flexors_m
        + itb * cfg.y_itb_m
    )
    return MuscleGroupForces(total, f_inter, gas, ham, rf, vasti, flexors, co_ext + co_flex, itb, frontal)


def leg_moments(dynamics, side: str, columns: dict[str, str | None] | None = None) -> dict[str, np.ndarray]:
    """The side's internal hip flexor, hip adductor and ankle dorsiflexor moments, N·m, from the ID columns.

    ``columns``: {"hip_flex", "hip_add", "ankle_dorsi"} → ID column, as :func:`leg_moment_columns`
    finds them in the model's tree; None: by the OpenSim names (``hip_flex*_<s>``, ``hip_add*_<s>``,
    ``ankle_angle*_<s>`` / ``ankle_flex*_<s>``), for a caller without the model.
    ``hip_add`` is None when the model has no hip adduction coordinate (a planar model).
    """
    if side not in ("r", "l"):
        raise UnloaderError(f"side must be 'r' or 'l', not {side!r}")
    if columns is None:
        columns = _columns_by_name(dynamics.force_names, side)
    hip, ankle, hip_add = columns["hip_flex"], columns["ankle_dorsi"], columns.get("hip_add")
    return {
        "hip_flex": dynamics.force(hip),
        "ankle_dorsi": dynamics.force(ankle),
        "hip_add": dynamics.force(hip_add) if hip_add else None,
        "columns": (hip, ankle),
        "hip_add_column": hip_add,
    }


_WHAT = {"hip_flex": "hip flexion", "hip_add": "hip adduction", "ankle_dorsi": "ankle flexion"}
_BY_NAME = {  # the OpenSim names (Gait2354/2392, Rajagopal, JAM): the leg's ID columns without the model's tree
    "hip_flex": r"hip_flex\w*_{s}_(moment|force)",
    "hip_add": r"hip_add\w*_{s}_(moment|force)",
    "ankle_dorsi": r"ankle_(angle|flex)\w*_{s}_(moment|force)",
}


def _column_by_name(force_names, side: str, key: str) -> str | None:
    """The one ID column named like :data:`_BY_NAME` [key], None when there is none; several are an error."""
    pattern = _BY_NAME[key].format(s=side)
    names = [n for n in force_names if re.fullmatch(pattern, n)]
    if len(names) > 1:
        raise UnloaderError(f"the inverse dynamics need exactly one {_WHAT[key]} column matching {pattern!r} for the "
                            f"compressive-force estimate; found {names}")
    return names[0] if names else None


def _columns_by_name(force_names, side: str) -> dict[str, str | None]:
    """The leg's ID columns by their OpenSim names (:data:`_BY_NAME`): for a caller without the model's tree."""
    columns = {key: _column_by_name(force_names, side, key) for key in _BY_NAME}
    for key in ("hip_flex", "ankle_dorsi"):
        if columns[key] is None:
            raise UnloaderError(f"the inverse dynamics need exactly one {_WHAT[key]} column matching "
                                f"{_BY_NAME[key].format(s=side)!r} for the compressive-force estimate; found none")
    return columns


# --------------------------------------------------------------------------- the leg's coordinates by structure

AXIS_WITHIN_DEG = 45.0  # a coordinate's rotation axis lies within this of the anatomical axis it stands for


def leg_coordinates(kmodel, side: str) -> dict[str, str | None] | None:
    """The leg's hip flexion, hip adduction and ankle coordinates found from the model's tree, whatever
    they are called (``hip_flexion_r``, JAM's ``hip_flex_r``, ``hip_flexion_left``, ``LeftHipFlexion``).

    The knee (found by structure, :mod:`pipeline.model.knee`) gives the thigh (its parent body) and
    the shank (its child). The hip is the first moving joint above the thigh, the ankle the moving
    joint below the shank on the way to the foot (the lowest body at the default pose); bodies
    welded on (lenhart2015's ``femur_distal_r``/``tibia_proximal_r``, implant segments) belong to
    their segment. Each coordinate-driven rotation axis of those joints is taken in the pelvis (the
    hip's parent body) at the default pose, after the joint's preceding rotations (a CustomJoint's
    body-fixed order); the pelvis axes are OpenSim's x anterior, y up, z to the right. Hip flexion:
    the hip rotation closest to z (medio-lateral); hip adduction: another one closest to x
    (antero-posterior); ankle: the ankle rotation closest to z (Gait2392's ankle axis is oblique,
    12° off z). Each must lie within :data:`AXIS_WITHIN_DEG` of its axis, else it is None (a planar
    model's hip has no adduction).

    Returns {"hip_flex", "hip_add", "ankle_dorsi"} → coordinate name or None, or None when the model
    has no tree or no knee on that side.

    Example
    -------
    >>> from pipeline.model.loader import load_model
    >>> leg_coordinates(load_model("lenhart2015", geometry=False), "l")
    {'hip_flex': 'hip_flex_l', 'hip_add': 'hip_add_l', 'ankle_dorsi': 'ankle_flex_l'}
    """
    found = _leg_coordinates(kmodel, side)
    return found[0] if found else None


def _leg_coordinates(kmodel, side: str) -> tuple[dict[str, str | None], dict[str, str]] | None:
    """:func:`leg_coordinates`, and for each coordinate not found what was looked at."""
    from pipeline.model import knee as tree

    sidecar = getattr(kmodel, "sidecar", None) or {}
    knee = (getattr(kmodel, "knees", None) or {}).get(side)
    joints = sidecar.get("joints")
    if not joints or knee is None:
        return None
    leg = "right" if side == "r" else "left"
    within = f"within {AXIS_WITHIN_DEG:g}° of the"
    by_child = {j["child"]: j for j in joints}
    hip = by_child.get(knee.femur_body)
    while hip is not None and not tree._moves(hip):  # welded thigh segments
        hip = by_child.get(hip["parent"])
    values = tree.zero_values(sidecar)  # the reference pose (standing), not the model's defaults
    poses = tree.body_poses(joints, values)
    up, lateral = tree.standing_directions(sidecar, poses)
    anterior = np.cross(up, lateral)
    ground = np.eye(3)  # the axes judged in ground, standing: whatever the pelvis frame's orientation
    if hip is None:
        hip_axes, at_hip = [], f"no moving joint above the {leg} thigh {knee.femur_body!r} (knee {knee.joint_name!r}'s parent body)"
    else:
        hip_axes, at_hip = _rotation_axes_in(ground, hip, poses, values), f"the {leg} hip joint {hip['name']!r} has no coordinate rotating"
    flexion = _closest(hip_axes, lateral)
    adduction = _closest([(c, a) for c, a in hip_axes if c != flexion], anterior)
    ankle_joint = _ankle_joint(joints, knee.tibia_body, poses, sidecar)
    ankle = _closest(_rotation_axes_in(ground, ankle_joint, poses, values), lateral) if ankle_joint else None
    at_ankle = (f"the {leg} ankle joint {ankle_joint['name']!r} (below the shank {knee.tibia_body!r}) has no coordinate rotating"
                if ankle_joint else f"no moving joint below the {leg} shank {knee.tibia_body!r} (knee {knee.joint_name!r}'s child body)")
    found = {"hip_flex": flexion, "hip_add": adduction, "ankle_dorsi": ankle}
    reasons = {
        "hip_flex": f"{at_hip} {within} medio-lateral axis" if hip else at_hip,
        "hip_add": f"{at_hip} {within} antero-posterior axis besides its flexion" if hip else at_hip,
        "ankle_dorsi": f"{at_ankle} {within} medio-lateral axis" if ankle_joint else at_ankle,
    }
    return found, {k: v for k, v in reasons.items() if found[k] is None}


def _rotation_axes_in(R_frame: np.ndarray, joint: dict, poses: dict, values: dict) -> list[tuple[str, np.ndarray]]:
    """(coordinate, unit axis in the frame whose ground rotation is ``R_frame``) of each rotation of
    ``joint`` driven by one coordinate, at the coordinate ``values`` (the preceding rotations applied:
    a CustomJoint's rotations are body-fixed, in listed order, :func:`pipeline.model.knee.joint_motion`)."""
    from pipeline.model import knee as tree

    R_parent = poses.get(joint["parent"], (np.eye(3), np.zeros(3)))[0]
    R = R_frame.T @ R_parent @ np.asarray(joint["parent_frame"]["rotation"], dtype=float)
    out = []
    for axis in joint["axes"]:
        if axis["kind"] != "rotation":
            continue
        direction = np.asarray(axis["axis"], dtype=float)
        if len(axis["coordinates"]) == 1:
            out.append((axis["coordinates"][0], R @ direction / np.linalg.norm(direction)))
        R = R @ tree._rot(direction, tree._axis_value(axis, values))
    return out


def _closest(axes: list[tuple[str, np.ndarray]], target: np.ndarray) -> str | None:
    """The coordinate whose axis is closest to ±``target``, if within :data:`AXIS_WITHIN_DEG`; else None."""
    if not axes:
        return None
    name, axis = max(axes, key=lambda item: abs(float(item[1] @ target)))
    return name if abs(float(axis @ target)) >= np.cos(np.radians(AXIS_WITHIN_DEG)) else None


def _ankle_joint(joints: list[dict], shank: str, poses: dict, sidecar: dict) -> dict | None:
    """The moving joint below the ``shank`` segment (the shank and the bodies welded below it) whose
    branch reaches lowest at the default pose (along −gravity): the ankle, on the way to the foot."""
    from pipeline.model import knee as tree

    children: dict[str, list[dict]] = {}
    for joint in joints:
        children.setdefault(joint["parent"], []).append(joint)
    gravity = np.asarray(sidecar.get("gravity", [0.0, -9.80665, 0.0]), dtype=float)
    up = -gravity / np.linalg.norm(gravity) if np.linalg.norm(gravity) > 0 else np.array([0.0, 1.0, 0.0])

    def lowest(body: str) -> float:
        height = float(poses[body][1] @ up) if body in poses else np.inf
        return min([height] + [lowest(j["child"]) for j in children.get(body, [])])

    candidates, segment = [], [shank]
    while segment:
        for joint in children.get(segment.pop(), []):
            if tree._moves(joint):
                candidates.append(joint)
            else:  # welded on: the same segment
                segment.append(joint["child"])
    return min(candidates, key=lambda j: lowest(j["child"])) if candidates else None


def leg_coordinate_senses(kmodel, side: str, columns: dict[str, str | None], delta_rad: float = 1e-3) -> dict[str, float]:
    """±1 per leg moment so that sense × generalized force is the anatomical internal moment.

    Most OpenSim models give the left leg's coordinates the right leg's anatomical sense (+ hip
    flexion, + adduction, + dorsiflexion), but not all: JAM's lenhart2015 and DM turn
    ``hip_add_l`` about +X, so + abducts the left hip. The sense is read off the model itself,
    by forward kinematics from the reference pose (every coordinate 0; up against gravity, right and
    anterior of :func:`pipeline.model.knee.standing_directions`; OpenSim: Y up, Z right, X anterior):
    +δ of the hip flexion coordinate moves the knee anteriorly, of the hip adduction
    coordinate medially (−Z right, +Z left), of the ankle coordinate tilts the foot's anterior
    axis up. ``columns``: {"hip_flex", "hip_add", "ankle_dorsi"} → ID column (None: no such
    coordinate). Senses default to +1 where the motion says nothing (a coordinate that moves
    neither body).

    Found once per model and arguments (the senses are the model's; a batch worker's loaded
    models are kept per process and each trial gets an equal copy,
    :func:`pipeline.control.plant.same_model`): four forward-kinematics sweeps of a full-body
    model otherwise repeated on every trial.
    """
    from pipeline.control.plant import same_model

    key = (side, tuple(columns.items()), float(delta_rad))
    for known, known_key, senses in _SENSES:
        if known_key == key and same_model(known, kmodel):  # each trial's load of a model file is an equal copy
            return dict(senses)
    senses = _leg_coordinate_senses(kmodel, side, columns, delta_rad)
    _SENSES.insert(0, (kmodel, key, dict(senses)))
    del _SENSES[16:]
    return senses


_SENSES: list = []  # per process: (the model, (side, columns, δ), its senses), the newest first


def _leg_coordinate_senses(kmodel, side: str, columns: dict[str, str | None], delta_rad: float) -> dict[str, float]:
    """:func:`leg_coordinate_senses` computed."""
    names = list(kmodel.coordinate_names)
    knee = kmodel.knees.get(side) if getattr(kmodel, "knees", None) else None
    tibia = getattr(knee, "tibia_body", None) or f"tibia_{side}"
    bodies = kmodel.body_names
    from pipeline.model import knee as tree

    sidecar = getattr(kmodel, "sidecar", None) or {}
    up, right = tree.standing_directions(sidecar) if sidecar.get("joints") else (np.array([0.0, 1.0, 0.0]),
                                                                                  np.array([0.0, 0.0, 1.0]))
    anterior = np.cross(up, right)
    medial = -right if side == "r" else right
    base = np.zeros((1, len(names)))  # the reference pose (standing), whatever the model's defaults
    origins0, rotations0, _ = body_poses(kmodel, base)
    senses = {}
    for key, column in columns.items():
        coordinate = re.sub(r"_(moment|force)$", "", column) if column else None
        if coordinate not in names:
            senses[key] = 1.0
            continue
        moved = base.copy()
        moved[0, names.index(coordinate)] += delta_rad
        origins, rotations, _ = body_poses(kmodel, moved)
        if key == "ankle_dorsi":
            turned = [b for b in range(len(bodies)) if not np.allclose(rotations[0, b], rotations0[0, b], atol=1e-12)]
            if turned:  # the foot's axis nearest anterior tilts up (dorsiflexion) or down
                R0, R1 = rotations0[0, turned[0]], rotations[0, turned[0]]
                k = int(np.argmax(np.abs(R0.T @ anterior)))
                change = float((R1[:, k] - R0[:, k]) @ up) * np.sign(R0[:, k] @ anterior)
            else:
                change = 0.0
        elif tibia in bodies:
            shift = origins[0, bodies.index(tibia)] - origins0[0, bodies.index(tibia)]
            change = float(shift @ anterior) if key == "hip_flex" else float(shift @ medial)
        else:
            change = 0.0
        senses[key] = -1.0 if change < 0 else 1.0
    return senses


def body_poses(kmodel, coords) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """:func:`pipeline.model.kinematics.body_poses` of every body on the thread's scratch ``pin.Data``
    (:func:`pipeline.control.plant.scratch_data`) instead of a new one: the same numbers."""
    from pipeline.control.plant import scratch_data
    from pipeline.model.kinematics import body_poses as poses

    return poses(kmodel, coords, data=scratch_data(kmodel))


def compression_from_dynamics(
    dynamics, side: str, cfg: CompressionConfig | None = None, senses: dict[str, float] | None = None,
    columns: dict[str, str | None] | None = None,
) -> tuple[MuscleGroupForces, str]:
    """The muscle-group estimate on a :class:`~pipeline.dynamics.DynamicsResult`, and its source line.

    ``columns`` (:func:`leg_moment_columns`): the leg's hip and ankle ID columns found in the
    model's tree; None: by their OpenSim names.

    ``senses`` (:func:`leg_coordinate_senses`): ±1 per leg moment (``hip_flex``, ``hip_add``,
    ``ankle_dorsi``) turning the model's generalized forces into anatomical moments; default +1
    (the OpenSim convention of Gait2354/2392 and Rajagopal models on both legs).
    """
    cfg = cfg or CompressionConfig()
    senses = {"hip_flex": 1.0, "hip_add": 1.0, "ankle_dorsi": 1.0, **(senses or {})}
    from pipeline.dynamics import knee_axial_force

    legs = leg_moments(dynamics, side, columns)
    hip_add = senses["hip_add"] * legs["hip_add"] if legs["hip_add"] is not None else 0.0
    forces = muscle_group_forces(
        knee_axial_force(dynamics), dynamics.kfm, senses["hip_flex"] * legs["hip_flex"],
        senses["ankle_dorsi"] * legs["ankle_dorsi"], cfg, M_hip_add=hip_add,
    )
    hip, ankle = legs["columns"]
    flipped = [k for k, v in senses.items() if v < 0]
    itb = (
        f"iliotibial band {cfg.itb_share:g} of hip abduction ({legs['hip_add_column']})"
        if legs["hip_add_column"] else "no iliotibial band (the model has no hip adduction coordinate)"
    )
    source = (
        f"muscle-group estimate from RNEA moments (knee kfm, {hip}, {ankle}): gastrocnemius {cfg.gastroc_share:g} "
        f"of plantarflexion, hamstrings {_hamstring_source(cfg)}, rectus femoris "
        f"{cfg.rectus_share:g} of hip flexion, {itb}, co-contraction {cfg.cocontraction:g}"
        + (f"; the model's {', '.join(flipped)} coordinate turned the other way (sense from its kinematics)" if flipped else "")
    )
    return forces, source


def _hamstring_source(cfg: CompressionConfig) -> str:
    if cfg.hamstring_rule == "share":
        return f"{cfg.hamstring_share:g} of hip extension"
    return "from hip extension and the knee's need by minimal squared stress"


def leg_moment_columns(dynamics, side: str, kmodel=None, model_file=None) -> dict[str, str | None]:
    """The ID columns of the side's hip flexion, hip adduction and ankle moments (for :func:`leg_moments`
    and :func:`leg_coordinate_senses`): those of the coordinates :func:`leg_coordinates` finds in
    ``kmodel``'s tree. A coordinate the tree does not show (no model, a model without its tree, an
    ankle joint turning about no medio-lateral axis) is looked for by its OpenSim name (warned when
    the tree was there); found neither way, the hip flexion or the ankle is an UnloaderError naming
    ``model_file`` and what is missing, the hip adduction is None (a planar model: no iliotibial band).
    """
    tree = _leg_coordinates(kmodel, side) if kmodel is not None else None
    if tree is None:
        return _columns_by_name(dynamics.force_names, side)
    coordinates, reasons = tree
    names = list(dynamics.force_names)
    columns = {}
    for key, coordinate in coordinates.items():
        column = next((c for c in (f"{coordinate}_moment", f"{coordinate}_force") if c in names), None) if coordinate else None
        if coordinate is None:
            column = _column_by_name(names, side, key)
            if column is not None:
                log.warning("%s: %s; the %s column %r is taken by its name", model_file or kmodel.name, reasons[key], _WHAT[key], column)
            elif key != "hip_add":
                raise UnloaderError(f"the compressive-force estimate needs the {_WHAT[key]} coordinate of the braced leg: "
                                    f"{reasons[key]} (and no column is named like {_BY_NAME[key].format(s=side)!r})",
                                    file=model_file or kmodel.name)
        elif column is None:
            raise UnloaderError(f"the inverse dynamics have no column of the model's {_WHAT[key]} coordinate "
                                f"{coordinate!r} for the compressive-force estimate", file=model_file or kmodel.name)
        columns[key] = column
    return columns


# --------------------------------------------------------------------------- coupled coordinates


@dataclass(frozen=True)
class Coupler:
    """An enforced OpenSim ``CoordinateCouplerConstraint``: ``q_dependent = f(q_independent)``."""

    dependent: str
    independent: str
    function: object  # pipeline.model.coupling function: value(x), derivative(x, order)


def coupler_constraints(model_file) -> list[Coupler]:
    """The enforced one-coordinate ``CoordinateCouplerConstraint``s of an ``.osim`` (none for a URDF).

    Rajagopal-family models couple the patella's ``knee_angle_r_beta`` to ``knee_angle_r``
    (``LinearFunction 1 0``); JAM and Gait models have none.

    Parsed once per process and file version (path, device, inode, size, modification and change
    times, once the file is older than 2 s, as :func:`pipeline.results.sha256` remembers digests): a
    batch worker's trials of one model do not parse its ``.osim`` again (31 ms for a 0.9 MB model).
    """
    from pipeline.files import remembered_per_file_version

    path = Path(model_file)
    if path.suffix.lower() != ".osim" or not path.is_file():
        return []
    return list(remembered_per_file_version(path, _COUPLERS, 16, lambda p: tuple(_read_couplers(p)), SETTLED_S))


_COUPLERS: dict = {}  # per process: the .osim's stat → its couplers (immutable)
SETTLED_S = 2.0  # a file last changed longer ago than this is remembered by its stat


def _read_couplers(path: Path) -> list[Coupler]:
    """:func:`coupler_constraints` read from the file."""
    import xml.etree.ElementTree as ET

    from pipeline.model.coupling import function_from_xml

    data = path.read_bytes()
    if b"CoordinateCouplerConstraint" not in data:  # no such element can be in the file: nothing to parse
        return []
    elements = _coupler_elements(data)
    if elements is None:
        elements = ET.parse(path).getroot().iter("CoordinateCouplerConstraint")
    couplers = []
    for element in elements:
        if (element.findtext("isEnforced") or "true").strip().lower() in ("false", "0"):
            continue
        independent = (element.findtext("independent_coordinate_names") or "").split()
        dependent = (element.findtext("dependent_coordinate_name") or "").strip()
        holder = element.find("coupled_coordinates_function")
        if len(independent) != 1 or not dependent or holder is None or not len(holder):
            continue
        scale = float(element.findtext("scale_factor") or 1.0)
        function = function_from_xml(list(holder)[0], file=path)
        couplers.append(Coupler(dependent, independent[0], _Scaled(function, scale)))
    return couplers


_COUPLER_ELEMENT = re.compile(rb"<CoordinateCouplerConstraint(?:\s[^>]*?)?(?:/>|>.*?</CoordinateCouplerConstraint\s*>)", re.DOTALL)
_COMMENT = re.compile(rb"<!--.*?-->", re.DOTALL)


def _coupler_elements(data: bytes) -> list | None:
    """The ``CoordinateCouplerConstraint`` elements of an ``.osim``'s bytes, each parsed alone; None where
    that is not safe (the whole file is parsed then).

    A full-body model is ~1 MB of XML around two small constraints (30 ms to parse whole). With its
    comments taken out (the property docs OpenSim writes), every ``<CoordinateCouplerConstraint``
    left is an element's start (in XML a ``<`` is markup outside comments, CDATA and processing
    instructions), so the elements are found by their tags and parsed one by one: the same elements,
    in document order. A file with CDATA sections, a DOCTYPE (entities) or an encoding other than
    UTF-8 is left to the full parser, as is an element that does not parse alone.
    """
    import xml.etree.ElementTree as ET

    lowered = data.lower()
    head = lowered[:200]
    if b"<![cdata[" in lowered or b"<!doctype" in lowered or b"<?" in data[2:]:  # the declaration aside, at 0
        return None
    if b"encoding=" in head and not re.search(rb"encoding=[\"']utf-?8[\"']", head):
        return None
    try:
        return [ET.fromstring(block) for block in _COUPLER_ELEMENT.findall(_COMMENT.sub(b"", data))]
    except ET.ParseError:
        return None


@dataclass(frozen=True)
class _Scaled:
    function: object
    scale: float

    def value(self, x):
        return self.scale * np.asarray(self.function.value(x), dtype=float)

    def derivative(self, x, order: int):
        return self.scale * np.asarray(self.function.derivative(x, order), dtype=float)


def with_consistent_couplers(dynamics, kmodel, couplers: list[Coupler], tolerance_rad: float = 0.02):
    """``dynamics`` with generalized forces as if every coupled coordinate obeyed its constraint.

    OpenSim's InverseDynamicsTool (and so the dynamics stage, which reproduces it) takes every
    coordinate from the file, constrained or not. A coupled coordinate written wrongly — the
    shipped ``rajagopal_walk`` file carries the patella's ``knee_angle_r_beta`` in degrees in a
    radians file (21.7 where the knee is 0.378 rad), so the 0.07 kg patella swings its
    translation splines far outside their range — corrupts every moment above it: the hip
    flexion moment reaches ±3.8 N·m/kg (walking: about ±1, Winter 2009) and with it the
    hamstrings/rectus femoris of the compressive-force estimate. The coupled body is a leaf,
    so its motion changes no other body's: the correction is the difference of two RNEAs
    without external loads, Δτ = τ(q', q̇', q̈') − τ(q, q̇, q̈), with q' the constrained values
    (f(q_i), f′q̇_i, f″q̇_i² + f′q̈_i). Exactly zero on a consistent file. Returns
    (dynamics, the coordinates corrected with their largest violation, rad).
    """
    names = list(dynamics.coordinate_names)
    bad = {}
    q, qd, qdd = (np.array(x, dtype=float, copy=True) for x in (dynamics.q, dynamics.qd, dynamics.qdd))
    for c in couplers:
        if c.dependent not in names or c.independent not in names:
            continue
        i, d = names.index(c.independent), names.index(c.dependent)
        x, xd, xdd = q[:, i], qd[:, i], qdd[:, i]
        target = c.function.value(x)
        violation = float(np.max(np.abs(q[:, d] - target))) if len(x) else 0.0
        if violation <= tolerance_rad:
            continue
        bad[c.dependent] = violation
        f1, f2 = c.function.derivative(x, 1), c.function.derivative(x, 2)
        q[:, d], qd[:, d], qdd[:, d] = target, f1 * xd, f2 * xd**2 + f1 * xdd
    if not bad:
        return dynamics, bad
    from pipeline.dynamics import run_rnea

    def forces(qq, vv, aa):
        pq, pv, pa, slopes = kmodel.configuration_and_slopes(qq, vv, aa)
        tau, _, _ = run_rnea(kmodel, pq, pv, pa, [], [])
        return np.asarray(kmodel.coordinate_forces(tau, pq, slopes=slopes))

    delta = forces(q, qd, qdd) - forces(dynamics.q, dynamics.qd, dynamics.qdd)
    log.warning(
        "coupled coordinates violate their CoordinateCouplerConstraint in the kinematics (%s); the "
        "compressive-force estimate uses the constrained values",
        ", ".join(f"{k} by up to {v:.3g} rad" for k, v in bad.items()),
    )
    return replace(dynamics, generalized_forces=np.asarray(dynamics.generalized_forces) + delta), bad
