"""``unloader reproduce``: the paper's scenario on the shipped subject01 trial.

Runs every stage on ``subject01_walk1`` (OpenSim's example subject, the closest to the
paper's: 72.6 kg and 1.80 m against 75–76 kg and 1.8 m), prints a table in the shape of the
paper's Table 1 with our numbers beside the paper's, and writes the four panels of its
Figure 8 (medial δ, separation angle θ_s, MCF, LCF over the gait cycle, for the unbraced
case and the three cases with peak separations 0.4°, 1.7°, 2.2°). The numbers need not
match: the README explains why they differ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.units import STANDARD_GRAVITY
from pipeline.config import RunConfig
from pipeline.files import atomic_write_text

PAPER_SATURATION_NM = 27.6  # paper sec. 3: smallest saturation torque with acceptable tracking


def _fmt(value, spec: str = ".2f") -> str:
    return "—" if value is None else format(value, spec)


def table1_text(rows: list[dict], *, required_torque_nm: float, body_mass: float) -> str:
    """Table 1 of the paper with our values beside its values (ours / paper)."""
    head = (
        f"{'case':<9}{'separation [deg]':>20}{'medial unloading [BW]':>26}"
        f"{'lateral overloading [BW]':>28}{'abduction torque [N·m/kg]':>30}  bone contact (M/L)"
    )
    lines = ["Table 1 — ours / paper (values at the second MCF peak)", head]
    for r in rows:
        if r["case"] not in ("case1", "case2", "case3"):
            continue
        lines.append(
            f"{r['case']:<9}"
            f"{_fmt(r['peak_separation_deg']) + ' / ' + _fmt(r['paper_peak_separation_deg']):>20}"
            f"{_fmt(r['medial_unloading_bw']) + ' / ' + _fmt(r['paper_medial_unloading_bw']):>26}"
            f"{_fmt(r['lateral_overloading_bw']) + ' / ' + _fmt(r['paper_lateral_overloading_bw']):>28}"
            f"{_fmt(r['abduction_torque_nm_per_kg']) + ' / ' + _fmt(r['paper_abduction_torque_nm_per_kg']):>30}"
            f"  {'yes' if r['medial_bone_contact'] else 'no'}/{'yes' if r['lateral_bone_contact'] else 'no'}"
        )
    lines.append(
        f"robust saturation torque: ours {required_torque_nm:.1f} N·m ({required_torque_nm / body_mass:.2f} N·m/kg)"
        f" / paper {PAPER_SATURATION_NM} N·m (0.36 N·m/kg)"
    )
    lines.append("comparators (paper): valgus brace 8° 0.82 / 0.55 BW; three-point double upright 0.3 / 0.2 BW, 0.1 N·m/kg")
    return "\n".join(lines)


def figure8(stages: dict, out: Path) -> Path:
    """The four panels of the paper's Figure 8 over the gait cycle, one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.ingest import normalise_to_gait_cycle
    from pipeline.plots import _CASE_STYLE, _save

    events, contact, unloading = stages["ingest"].events, stages["contact"], stages["unloading"]
    bw = unloading.body_mass * STANDARD_GRAVITY
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    panels = [
        (axes[0, 0], "(a) medial penetration δ [mm]", lambda c: c.delta_M * 1e3),
        (axes[0, 1], "(b) separation angle θ_s [deg]", lambda c: np.rad2deg(c.theta_s)),
        (axes[1, 0], "(c) medial contact force [BW]", lambda c: c.MCF / bw),
        (axes[1, 1], "(d) lateral contact force [BW]", lambda c: c.LCF / bw),
    ]
    for ax, label, get in panels:
        for name in ("unbraced", "case1", "case2", "case3"):
            case = unloading.cases[name]
            colour, style = _CASE_STYLE[name]
            pct, values = normalise_to_gait_cycle(contact.time, get(case), events)
            ax.plot(pct, values, color=colour, ls=style, label=f"{name} ({case.peak_separation_deg:.1f}°)")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0, 0].axhline(contact.config.h_s1 * 1e3, color="gray", lw=1)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("gait cycle [%]")
    fig.suptitle("Figure 8 — unloading on subject01 walk1 (our model)")
    return _save(fig, out)


def reproduce_paper(config: RunConfig, out_dir: str | Path, *, n_seeds: int = 1000) -> str:
    """Run the paper's scenario on subject01 walk1; returns the printable report.

    Besides Table 1 and Figure 8: the torque sweep over the paper's saturation levels, and a
    Monte Carlo over ``n_seeds`` realisations of the interaction torque (0: skipped).
    """
    from pipeline.control import monte_carlo
    from pipeline.unloading import table1_rows
    from pipeline.job import compute_stages, config_for, shipped_spec

    spec = shipped_spec("subject01_walk1")
    config = config_for(spec, config)
    outputs = compute_stages(spec, config)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figure = figure8(outputs.stages, out_dir / "figure8.png")
    sweep = outputs.stages["control_sweep"]
    text = table1_text(table1_rows(outputs.stages["unloading"]), required_torque_nm=sweep.smallest_t_max_nm, body_mass=spec.mass)
    text += "\n\nTorque sweep (paper: 27.6 N·m is the smallest acceptable saturation)\n" + sweep.table()
    if n_seeds > 0 and not config.control.disturbance_file:
        inputs = dict(outputs.control_inputs)
        mc = monte_carlo(inputs.pop("time"), inputs.pop("theta_des"), config.control, n_seeds, **inputs)
        text += "\n\nMonte Carlo over the interaction torque d(t)\n" + mc.summary()
    text += f"\n\nunloading: {outputs.stages['unloading'].message}\nFigure 8 panels: {figure}"
    atomic_write_text(out_dir / "table1.txt", text + "\n")
    return text
