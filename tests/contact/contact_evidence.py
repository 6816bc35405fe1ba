"""The evidence table of the compartment loads: each axial source × each arm choice on the shipped trials.

References the code did not produce: OpenSim 4.6's static-optimisation JointReaction
(subject01 on Gait2354: datasets/subject01; on Gait2392: datasets/gait2392, file level only),
OpenSim JAM's COMAK tibial cartilage contact (smith2019 knee, lenhart2015 overground_17:
tests/data/jam_walking.h5, total and regional medial/lateral forces), and the published
in-vivo ranges (Kutzner et al. 2010: 2.2-2.6 BW total in level walking; Erhart et al. 2010,
Kutzner 2013: 60-80 % medial; the issue's plausibility bounds total <= 3.2 BW, medial 1.2-2.6 BW).

``python tests/contact/contact_evidence.py`` prints the table (the README rows); the tests in
test_evidence.py assert each number.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

REPO = Path(__file__).resolve().parents[2]
JAM = REPO / "tests" / "data" / "jam_walking.h5"
JAM_BASE = "smith2019/forceset/Smith2018ArticularContactForce/tf_contact/tibia_cartilage/"
TRIALS = ("subject01_walk1", "lenhart2015_overground17")


@dataclass
class Row:
    trial: str
    axial: str
    arms: str
    moment: str
    total_peak_bw: float
    medial_peaks_bw: tuple[float, float]
    medial_valley_bw: float
    lateral_peak_bw: float
    lateral_min_stance_bw: float
    lateral_lift_off_stance: float  # fraction of stance frames
    medial_share_stance: float  # mean MCF/(MCF+LCF) over stance frames
    tissue_moment_max_nm: float
    total_vs_reference: dict  # name -> (rmse_bw, r)
    medial_vs_jam: tuple[float, float] | None
    lateral_vs_jam: tuple[float, float] | None


@functools.lru_cache(maxsize=None)
def trial_inputs(name: str):
    """Model (with meshes), trial and dynamics of a shipped trial, default configuration."""
    from pipeline.config import default_config
    from pipeline.dynamics import inverse_dynamics
    from pipeline.job import _load_trial, config_for, shipped_spec
    from pipeline.model import load_model

    from pipeline.datasets import trial_files

    spec = dataclasses.replace(shipped_spec(name), joint_reaction=trial_files(name).joint_reaction)  # the reference
    cfg = config_for(spec, default_config())
    km = load_model(spec.model, geometry=True)
    trial = _load_trial(spec, cfg, km)
    return spec, km, trial, inverse_dynamics(trial, km, cfg.dynamics)


@functools.lru_cache(maxsize=None)
def jam_reference():
    with h5py.File(JAM, "r") as f:
        return {
            "time": f["time"][:],
            "total": -f[JAM_BASE + "total_contact_force"][:, 1],
            "medial": -f[JAM_BASE + "regional_contact_force/4"][:, 1],
            "lateral": -f[JAM_BASE + "regional_contact_force/5"][:, 1],
        }


def stance(time, events) -> np.ndarray:
    """Frames from the braced gait cycle's heel strike to the next toe-off."""
    hs = float(events.cycle_start)
    toe_offs = np.asarray(events.toe_offs)
    to = float(toe_offs[toe_offs > hs][0]) if np.any(toe_offs > hs) else float(events.cycle_end)
    return (np.asarray(time) >= hs) & (np.asarray(time) <= to)


@functools.lru_cache(maxsize=None)
def contact_for(name: str, axial: str, arms: str, moment: str = "net", hamstring_rule: str = "minimal_stress"):
    """The contact stage as the job runs it, with one source/arm choice.

    ``moment``: 'net' (the default: net adduction moment + the muscle groups' frontal moment),
    'kam' (the net adduction moment alone) or 'joint_reaction' (the file's mx).
    ``hamstring_rule``: the estimate's (CompressionConfig.hamstring_rule; 'share' is the rule before
    the minimal-stress one).
    """
    from pipeline.contact import ContactConfig, contact_stage, knee_loads_from_trial
    from pipeline.contact_arms import arms_for_run
    from pipeline.knee_compression import CompressionConfig

    spec, km, trial, dyn = trial_inputs(name)
    cfg = ContactConfig(axial_source=axial, moment_source="net" if moment == "kam" else moment,
                        muscle_frontal_moment=moment != "kam", arms="fixed" if arms == "fixed40" else "mesh",
                        compression=CompressionConfig(hamstring_rule=hamstring_rule))
    loads = knee_loads_from_trial(trial, side=spec.side, cfg=cfg, dynamics=dyn, tibia_body=km.knee.tibia_body)
    return contact_stage(loads.time, loads.F_axial, loads.M_add, cfg, **arms_for_run(km, dyn, loads, cfg))


def _rmse_r(t, y, t_ref, y_ref, bw):
    from pipeline.compare import compare_curves

    inside = (t_ref >= t.min()) & (t_ref <= t.max())
    m = compare_curves(t_ref[inside], np.interp(t_ref[inside], t, y) / bw, y_ref[inside] / bw)
    return round(m.rmse_bw, 3), round(m.r, 3)


def row(name: str, axial: str, arms: str, moment: str = "net", hamstring_rule: str = "minimal_stress") -> Row:
    from pipeline.compare import peak_pair
    from pipeline.units import STANDARD_GRAVITY

    spec, km, trial, dyn = trial_inputs(name)
    c = contact_for(name, axial, arms, moment, hamstring_rule)
    bw = spec.mass * STANDARD_GRAVITY
    st = stance(c.time, trial.events)
    i1, i2 = peak_pair(c.time[st], c.MCF[st])
    valley = float(np.min(c.MCF[st][i1 : i2 + 1])) if i2 > i1 else float(c.MCF[st][i1])
    refs = {}
    if trial.joint_reaction is not None:
        jr = trial.joint_reaction
        refs["opensim_so_jr"] = _rmse_r(c.time, c.F_axial, np.asarray(jr.time), -np.asarray(jr.column("knee_r_on_tibia_r_in_tibia_r_fy")), bw)
    med_jam = lat_jam = None
    if name.startswith("lenhart2015"):
        jam = jam_reference()
        refs["jam_comak"] = _rmse_r(c.time, c.F_axial, jam["time"], jam["total"], bw)
        med_jam = _rmse_r(c.time, c.MCF, jam["time"], jam["medial"], bw)
        lat_jam = _rmse_r(c.time, c.LCF, jam["time"], jam["lateral"], bw)
    loaded = st & (c.MCF + c.LCF > 0)
    return Row(
        trial=name, axial=axial, arms=arms, moment=moment,
        total_peak_bw=round(float(np.max(c.F_axial[st])) / bw, 3),
        medial_peaks_bw=(round(float(c.MCF[st][i1]) / bw, 3), round(float(c.MCF[st][i2]) / bw, 3)),
        medial_valley_bw=round(valley / bw, 3),
        lateral_peak_bw=round(float(np.max(c.LCF[st])) / bw, 3),
        lateral_min_stance_bw=round(float(np.min(c.LCF[st])) / bw, 3),
        lateral_lift_off_stance=round(float(np.mean(c.LCF[st] <= 0)), 3),
        medial_share_stance=round(float(np.mean(c.MCF[loaded] / (c.MCF[loaded] + c.LCF[loaded]))), 3),
        tissue_moment_max_nm=round(float(np.max(np.abs(c.tissue_moment[st]))), 2),
        total_vs_reference=refs, medial_vs_jam=med_jam, lateral_vs_jam=lat_jam,
    )


# OpenSim 4.6 static-optimisation JointReaction files (knee on the tibia, in the tibia frame): (trial, side) -> file, column
SO_REFERENCES = {
    ("subject01_walk1", "r"): ("subject01/subject01_walk1_jr_knee_in_tibia.sto", "knee_r_on_tibia_r_in_tibia_r_fy"),
    ("gait2392_walk1", "r"): ("gait2392/subject01_walk1_jr_knee_in_tibia.sto", "knee_r_on_tibia_r_in_tibia_r_fy"),
    ("gait2392_walk1", "l"): ("gait2392/subject01_walk1_jr_knee_l_in_tibia.sto", "knee_l_on_tibia_l_in_tibia_l_fy"),
}


@dataclass
class Agreement:
    """The estimate's total force against a model reference (BW): over the record and at the stance's landmarks."""

    reference: str
    rmse_bw: float  # over the reference's frames inside the analysed window
    r: float
    first_peak_bw: tuple[float, float]  # (estimate, reference): maxima of the first half of the braced stance
    second_peak_bw: tuple[float, float]
    valley_bw: tuple[float, float]  # minima between each curve's own peaks


@functools.lru_cache(maxsize=None)
def estimate_for(name: str, side: str, hamstring_rule: str):
    """The muscle-group estimate (N) as the job computes it on a shipped trial braced on ``side``: (time, F, events, bw)."""
    from pipeline.config import default_config
    from pipeline.dynamics import inverse_dynamics
    from pipeline.job import _load_trial, config_for, shipped_spec
    from pipeline.knee_compression import (CompressionConfig, compression_from_dynamics, coupler_constraints,
                                           leg_coordinate_senses, leg_moment_columns, with_consistent_couplers)
    from pipeline.model import load_model
    from pipeline.units import STANDARD_GRAVITY

    spec = dataclasses.replace(shipped_spec(name), side=side, joint_reaction=None, muscle_forces=None, inverse_dynamics=None)
    cfg = config_for(spec, default_config())
    km = load_model(spec.model, geometry=False, side=side)
    trial = _load_trial(spec, cfg, km)
    dyn, _ = with_consistent_couplers(inverse_dynamics(trial, km, cfg.dynamics), km, coupler_constraints(spec.model))
    senses = leg_coordinate_senses(km, side, leg_moment_columns(dyn, side))
    forces, _ = compression_from_dynamics(dyn, side, CompressionConfig(hamstring_rule=hamstring_rule), senses)
    return np.asarray(dyn.time), forces.F_axial, trial.events, spec.mass * STANDARD_GRAVITY


def _landmarks(t, y):
    from pipeline.compare import peak_pair

    i1, i2 = peak_pair(t, y)
    return float(y[i1]), float(y[i2]), float(np.min(y[i1 : i2 + 1]))


def agreement(name: str, side: str, hamstring_rule: str = "minimal_stress") -> Agreement:
    """The estimate against OpenSim's SO JointReaction (SO_REFERENCES) or, on lenhart2015, JAM COMAK's total contact force."""
    from pipeline.opensim.storage import read_storage

    t, F, events, bw = estimate_for(name, side, hamstring_rule)
    if name.startswith("lenhart2015"):
        jam = jam_reference()
        reference, t_ref, y_ref = "jam_comak", jam["time"], jam["total"]
    else:
        file, column = SO_REFERENCES[(name, side)]
        jr = read_storage(REPO / "datasets" / file)
        reference, t_ref, y_ref = "opensim_so_jr", np.asarray(jr.time), -np.asarray(jr.column(column))
    rmse, r = _rmse_r(t, F, t_ref, y_ref, bw)
    st = stance(t, events) & (t >= t_ref.min()) & (t <= t_ref.max())
    est, ref = _landmarks(t[st], F[st] / bw), _landmarks(t[st], np.interp(t[st], t_ref, y_ref) / bw)
    pair = lambda k: (round(est[k], 3), round(ref[k], 3))  # noqa: E731
    return Agreement(reference, rmse, r, pair(0), pair(1), pair(2))


AGREEMENT_CASES = (*SO_REFERENCES, ("lenhart2015_overground17", "r"))


def table() -> list[Row]:
    rows = []
    for name in TRIALS:
        has_jr = trial_inputs(name)[2].joint_reaction is not None
        for axial in (("joint_reaction", "estimate") if has_jr else ("estimate",)):
            for arms in ("fixed40", "mesh"):
                rows.append(row(name, axial, arms))
        rows.append(row(name, "estimate", "mesh", "kam"))
        if has_jr:
            rows.append(row(name, "joint_reaction", "fixed40", "joint_reaction"))
    return rows


if __name__ == "__main__":  # pragma: no cover - prints the README table
    print("| trial | knee | reference | hamstrings | total RMSE | r | 1st peak est / ref | 2nd peak est / ref | valley est / ref |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, side in AGREEMENT_CASES:
        for rule in ("share", "minimal_stress"):
            a = agreement(name, side, rule)
            print(f"| {name} | {side} | {a.reference} | {rule} | {a.rmse_bw:.2f} | {a.r:.3f} | {a.first_peak_bw[0]:.2f} / {a.first_peak_bw[1]:.2f} | "
                  f"{a.second_peak_bw[0]:.2f} / {a.second_peak_bw[1]:.2f} | {a.valley_bw[0]:.2f} / {a.valley_bw[1]:.2f} |")
    for rule in ("share", "minimal_stress"):
        r = row("lenhart2015_overground17", "estimate", "mesh", "net", rule)
        print(f"lenhart2015 vs JAM COMAK regional ({rule}, mesh arms): medial RMSE {r.medial_vs_jam[0]:.2f} BW r {r.medial_vs_jam[1]:.2f}, "
              f"lateral RMSE {r.lateral_vs_jam[0]:.2f} BW r {r.lateral_vs_jam[1]:.2f}")
    print()
    print("| trial | F_axial | arms | M_add | total peak | medial 1st/2nd peak | medial valley | lateral peak | lateral min (stance) | lateral lift-off | medial share | tissue max | total vs ref (RMSE, r) | medial / lateral vs JAM |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in table():
        refs = "; ".join(f"{k} {v[0]:.2f} BW, {v[1]:.2f}" for k, v in r.total_vs_reference.items())
        jam = f"{r.medial_vs_jam[0]:.2f}/{r.lateral_vs_jam[0]:.2f} BW (r {r.medial_vs_jam[1]:.2f}/{r.lateral_vs_jam[1]:.2f})" if r.medial_vs_jam else ""
        print(f"| {r.trial} | {r.axial} | {r.arms} | {r.moment} | {r.total_peak_bw:.2f} | {r.medial_peaks_bw[0]:.2f}/{r.medial_peaks_bw[1]:.2f} | "
              f"{r.medial_valley_bw:.2f} | {r.lateral_peak_bw:.2f} | {r.lateral_min_stance_bw:.2f} | {100 * r.lateral_lift_off_stance:.0f} % | "
              f"{100 * r.medial_share_stance:.0f} % | {r.tissue_moment_max_nm:.1f} N·m | {refs} | {jam} |")
