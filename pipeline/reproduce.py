"""``unloader reproduce``: the paper's scenario on the shipped subject01 trial.

Runs every stage on ``subject01_walk1`` (OpenSim's example subject, the closest to the
paper's: 72.6 kg and 1.80 m against 75–76 kg and 1.8 m), prints a table in the shape of the
paper's Table 1 with our numbers beside the paper's, and writes the four panels of its
Figure 8 (medial δ, separation angle θ_s, MCF, LCF over the gait cycle, for the unbraced
case and the three cases with peak separations 0.4°, 1.7°, 2.2°). Each Table 1 cell is
printed as ours / paper and their ratio; the torque column compares the same quantity (the
brace torque holding the case's correction: ours from the knee-coupled closed loop) and our
quasi-static contact-moment change is printed under its own label.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.units import STANDARD_GRAVITY
from pipeline.config import RunConfig
from pipeline.files import atomic_write_text

PAPER_SATURATION_NM = 27.6  # paper sec. 3: smallest saturation torque with acceptable tracking

#: What each Table 1 column compares. The paper's "abduction torque" is the torque its brace must
#: apply to hold the case's correction; ours in that column is the closed-loop required brace
#: torque against the knee's contact moment (coupled plant), per kg. Our quasi-static change of
#: the condyles' frontal moment is a different quantity and printed under its own label.
TABLE1_COLUMNS = {
    "peak_separation_deg": "separation [deg]",
    "medial_unloading_bw": "medial unloading [BW]",
    "lateral_overloading_bw": "lateral overloading [BW]",
    "brace_torque_nm_per_kg": "brace torque [N·m/kg] (ours: closed-loop required torque; paper: 'abduction torque')",
}


def _fmt(value, spec: str = ".2f") -> str:
    return "—" if value is None or (isinstance(value, float) and not np.isfinite(value)) else format(value, spec)


def table1_cells(rows: list[dict], sweep, body_mass: float) -> dict[str, dict[str, tuple]]:
    """Per paper case and column: (ours, paper, ours / paper or None). Brace torque per kg from the sweep."""
    required = dict(zip(sweep.case_names, np.asarray(sweep.case_required_t_max_nm, dtype=float)))
    cells = {}
    for r in rows:
        if r["case"] not in ("case1", "case2", "case3"):
            continue
        ours = {
            "peak_separation_deg": r["peak_separation_deg"],
            "medial_unloading_bw": r["medial_unloading_bw"],
            "lateral_overloading_bw": r["lateral_overloading_bw"],
            "brace_torque_nm_per_kg": float(required.get(r["case"], np.nan)) / body_mass,
        }
        paper = {
            "peak_separation_deg": r["paper_peak_separation_deg"],
            "medial_unloading_bw": r["paper_medial_unloading_bw"],
            "lateral_overloading_bw": r["paper_lateral_overloading_bw"],
            "brace_torque_nm_per_kg": r["paper_abduction_torque_nm_per_kg"],
        }
        cells[r["case"]] = {
            key: (ours[key], paper[key], ours[key] / paper[key] if paper[key] and np.isfinite(ours[key]) else None)
            for key in TABLE1_COLUMNS
        }
    return cells


def table1_text(rows: list[dict], sweep, *, body_mass: float, curve=None) -> str:
    """Table 1 of the paper with ours beside its values: ``ours / paper (×ratio)`` per cell."""
    cells = table1_cells(rows, sweep, body_mass)
    lines = ["Table 1 — ours / paper (×ours÷paper); values at the second MCF peak"]
    for key, label in TABLE1_COLUMNS.items():
        lines.append(f"  {label}")
        for case, row in cells.items():
            ours, paper, ratio = row[key]
            lines.append(f"    {case:<6} {_fmt(ours, '.3f'):>8} / {_fmt(paper):<5} (×{_fmt(ratio)})")
    moment = {r["case"]: r["abduction_torque_nm_per_kg"] for r in rows}
    lines.append("  contact-moment change [N·m/kg] (quasi-static MCF·r_MA − LCF·r_LA change; NOT the paper's column): "
                 + ", ".join(f"{c} {_fmt(moment[c])}" for c in cells))
    bone = {r["case"]: (r["medial_bone_contact"], r["lateral_bone_contact"]) for r in rows}
    lines.append("  bone contact (medial/lateral): " + ", ".join(
        f"{c} {'yes' if bone[c][0] else 'no'}/{'yes' if bone[c][1] else 'no'}" for c in cells))
    req = sweep.smallest_t_max_nm
    lines.append(
        f"required brace torque of the tracked correction: ours {req:.1f} N·m ({req / body_mass:.2f} N·m/kg)"
        f" / paper {PAPER_SATURATION_NM} N·m (0.36 N·m/kg) (×{req / PAPER_SATURATION_NM:.2f})"
    )
    if curve is not None:
        lines.append(
            f"the paper's {PAPER_SATURATION_NM} N·m delivers here {curve.paper_t_max_medial_unloading_bw:.2f} BW medial "
            f"unloading and {curve.paper_t_max_lateral_overloading_bw:.2f} BW lateral overload in closed loop"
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

    Besides Table 1 and Figure 8: the torque sweep over the paper's saturation levels, the
    unloading-per-torque curve, and a Monte Carlo of the required torque over ``n_seeds``
    samples of the knee's uncertainty and d(t) (one gait cycle each; 0: skipped).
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
    sweep, curve = outputs.stages["control_sweep"], outputs.stages["brace_unloading"]
    text = table1_text(table1_rows(outputs.stages["unloading"]), sweep, body_mass=spec.mass, curve=curve)
    text += "\n\nTorque sweep (paper: 27.6 N·m is the smallest acceptable saturation)\n" + sweep.table()
    text += "\n\nUnloading per N·m (closed loop, tracked correction)\n" + curve.table()
    if n_seeds > 0 and not config.control.disturbance_file:
        inputs = dict(outputs.control_inputs)
        mc = monte_carlo(inputs.pop("time"), inputs.pop("theta_des"), config.control, n_seeds, n_cycles=1, **inputs)
        text += "\n\nMonte Carlo of the required torque over contact stiffness, arms, axial load and d(t)\n" + mc.summary()
    text += f"\n\nunloading: {outputs.stages['unloading'].message}\nFigure 8 panels: {figure}"
    atomic_write_text(out_dir / "table1.txt", text + "\n")
    return text
