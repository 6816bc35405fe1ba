"""Gait-cycle figures of one trial's results (PNG, matplotlib without a display).

Every curve is drawn over 0–100 % of the gait cycle (heel strike to heel strike of the
tracked foot, ``pipeline.ingest.normalise_to_gait_cycle``); the closed-loop control, which
runs over several cycles, is drawn over its last simulated cycle. Angles are shown in
degrees and penetration depths in mm (edges only: the data stay SI).
"""

from __future__ import annotations

import contextlib
import gc
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display: figures go to files
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.units import STANDARD_GRAVITY
from pipeline.files import publish, temporary_beside  # noqa: E402
from pipeline.ingest import normalise_to_gait_cycle  # noqa: E402

_CASE_STYLE = {"unbraced": ("k", "-"), "case1": ("tab:blue", "--"), "case2": ("tab:green", "-"),
               "case3": ("tab:red", "-."), "eq8": ("tab:purple", ":")}


PNG_OPTIONS = {"compress_level": 1}  # zlib's fastest level: the same pixels, files ~10 % larger, encoding 3x faster


_pooling = [False]  # True while plot_all draws
_POOL: dict = {}  # nrows -> (figure, axes) of _axes, reused while plot_all draws (see _reused)
_SPARE: dict = {}  # figure name -> (figure, axes) made ahead (prepare_figure), used by that figure once
_LAYOUTS = {"torque_sweep": ((), {"figsize": (7, 3.2)}),  # plt.subplots' arguments of the figures not pooled
            "unloading_per_torque": ((2, 1), {"figsize": (7, 6), "sharex": True})}


@contextlib.contextmanager
def _drawing():
    """How the figures are drawn, the same pixels at half the cost (``tests/results/test_plots.py``):

    - the cyclic garbage collector paused: matplotlib's artists make many reference cycles, and
      each full collection walks every object of the process (in the run's plotting process,
      the whole pipeline's), which was half of the plots' time; the figures are closed as they
      are written, their memory collected once collection resumes;
    - each title at y = 1 (``axes.titley``) instead of matplotlib's automatic placement, which
      measures every tick label to clear those above the axes — there are none here, so the
      automatic place is y = 1 too — a third of a figure's drawing time;
    - the gait-cycle figures of one layout drawn into one figure, emptied in between (:func:`_reused`).
    """
    enabled = gc.isenabled()
    gc.disable()
    _pooling[0] = True
    try:
        with matplotlib.rc_context({"axes.titley": 1.0}):
            yield
    finally:
        _pooling[0] = False
        for fig, _ in [*_POOL.values(), *_SPARE.values()]:
            plt.close(fig)
        _POOL.clear()
        _SPARE.clear()
        if enabled:
            gc.enable()


def _throwaway_figure() -> None:
    """A small log-axis figure drawn at the figures' resolution: the labels 10⁻⁵ to 10³ of the
    log axes are laid out (mathtext, kept by matplotlib per text and resolution) for the sweep's
    figures, drawn last."""
    import io

    fig, ax = plt.subplots(figsize=(2, 1.5))
    ax.semilogy([0, 1], [1e-5, 1e3], "o-", label="a")
    ax.set_title("warm-up")
    ax.set_xlabel("x [%]")
    ax.legend(fontsize=7)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, pil_kwargs=PNG_OPTIONS)
    plt.close(fig)


def ahead_of_time() -> list:
    """What a drawing process can do while it waits for stages (inside :func:`_drawing`), in
    order: the empty figures of the unloading per N·m and of the torque sweep (the last stages
    computed, :func:`prepare_figure`), the one-row gait-cycle figure of the pool, then the
    throwaway figure (the least of it is used later). The figures drawn
    afterwards have the same pixels (``tests/results/test_plots.py``,
    ``tests/results/test_plot_process.py``)."""
    return [lambda: prepare_figure("unloading_per_torque"), lambda: prepare_figure("torque_sweep"),
            lambda: _axes("", "", nrows=1) if 1 not in _POOL else None, _throwaway_figure]


def prepare_figure(name: str) -> None:
    """Make the empty figure of ``name`` (a key of :data:`_LAYOUTS`) now, for its drawing to use; within :func:`_drawing` only."""
    if _pooling[0] and name not in _SPARE:
        args, kwargs = _LAYOUTS[name]
        _SPARE[name] = plt.subplots(*args, **kwargs)


def _new_figure(name: str):
    """(figure, axes) for the figure ``name``: the one :func:`prepare_figure` made, else a new one."""
    spare = _SPARE.pop(name, None)
    if spare is not None:
        return spare
    args, kwargs = _LAYOUTS[name]
    return plt.subplots(*args, **kwargs)


def _cycle(events, time, values):
    percent, resampled = normalise_to_gait_cycle(time, values, events)
    return percent, resampled


def _save(fig, path: Path, *, fixed_margins: bool = False) -> Path:
    """Write a figure atomically (temporary name, then rename) and close it.

    ``fixed_margins``: one column of axes with a title above — margins in inches instead of
    ``bbox_inches="tight"``, whose layout pass is a third of such a figure's time (the run's
    plots); other figures (suptitles, grids of axes) keep the tight bounding box.
    """
    temporary = temporary_beside(path, suffix=".png")
    if fixed_margins:
        width, height = fig.get_size_inches()
        fig.subplots_adjust(left=1.0 / width, right=1 - 0.2 / width, top=1 - 0.4 / height, bottom=0.55 / height)
    try:
        fig.savefig(temporary, dpi=110, pil_kwargs=PNG_OPTIONS, **({} if fixed_margins else {"bbox_inches": "tight"}))
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    finally:
        if not any(fig is pooled for pooled, _ in _POOL.values()):
            plt.close(fig)
    return publish(temporary, path)


def _reused(nrows: int):
    """A figure of ``nrows`` gait-cycle axes from the pool, emptied; None outside plot_all or the first time.

    Drawing into the same figure again keeps its axes and their tick objects, whose creation is
    a third of a figure's time; everything drawn is removed and the axes are as new: limits,
    colour cycle, titles, labels (pixel for pixel a new figure's, ``tests/results/test_plots.py``).
    """
    pooled = _POOL.get(nrows)
    if pooled is None:
        return None
    fig, axes = pooled
    # a new figure's layout: the axes' place enters the data limits of axhline's blended transform
    # (to the last bit), and with them the autoscaled limits
    fig.subplots_adjust(**{k: matplotlib.rcParams[f"figure.subplot.{k}"] for k in ("left", "right", "top", "bottom", "hspace", "wspace")})
    for ax in axes:
        for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts]:
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.set_prop_cycle(None)
        ax.ignore_existing_data_limits = True
        ax.set_autoscale_on(True)
        ax.set_title("")
        ax.set_ylabel("")
        ax.set_xlabel("")
        ax.relim()
    return fig, axes


def _axes(title: str, ylabel: str, nrows: int = 1):
    reused = _reused(nrows) if _pooling[0] else None
    if reused is not None:
        fig, axes = reused
        axes[0].set_title(title)
        for ax in axes:
            ax.set_ylabel(ylabel)
        axes[-1].set_xlabel("gait cycle [%]")
        return fig, axes
    fig, axes = plt.subplots(nrows, 1, figsize=(7, 3.2 * nrows), sharex=True, squeeze=False)
    if _pooling[0]:
        _POOL[nrows] = (fig, axes[:, 0])
    axes[0, 0].set_title(title)
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("gait cycle [%]")
    return fig, axes[:, 0]


def knee_moments(events, dynamics, out: Path) -> Path:
    """External knee adduction and flexion moments, N·m/kg."""
    fig, (ax1, ax2) = _axes("External knee moments", "", nrows=2)
    pct, kam = _cycle(events, dynamics.time, dynamics.kam_per_kg)
    _, kfm = _cycle(events, dynamics.time, dynamics.kfm_per_kg)
    ax1.plot(pct, kam, "tab:red")
    ax1.set_ylabel("adduction [N·m/kg]")
    ax2.plot(pct, kfm, "tab:blue")
    ax2.set_ylabel("flexion [N·m/kg]")
    return _save(fig, out, fixed_margins=True)


def penetration(events, contact, unloading, out: Path) -> Path:
    """Penetration depth per compartment against the critical depth h_s1, mm."""
    fig, (ax1, ax2) = _axes("Cartilage penetration depth", "δ [mm]", nrows=2)
    for name, case in unloading.cases.items():
        colour, style = _CASE_STYLE.get(name, ("gray", "-"))
        pct, dm = _cycle(events, contact.time, case.delta_M * 1e3)
        _, dl = _cycle(events, contact.time, case.delta_L * 1e3)
        ax1.plot(pct, dm, color=colour, ls=style, label=name)
        ax2.plot(pct, dl, color=colour, ls=style, label=name)
    ax1.axhline(contact.config.h_s1 * 1e3, color="gray", lw=1, label="h_s1 (bone contact)")
    ax2.axhline(contact.config.h_lateral * 1e3, color="gray", lw=1, label="lateral cartilage layer")
    ax1.set_ylabel("medial δ [mm]")
    ax2.set_ylabel("lateral δ [mm]")
    ax1.legend(fontsize=7, ncol=3)
    return _save(fig, out, fixed_margins=True)


def compartment_forces(events, contact, unloading, out: Path) -> Path:
    """Medial and lateral contact forces per case, in body weights."""
    bw = unloading.body_mass * STANDARD_GRAVITY
    fig, (ax1, ax2) = _axes("Compartment contact forces", "", nrows=2)
    for name, case in unloading.cases.items():
        colour, style = _CASE_STYLE.get(name, ("gray", "-"))
        pct, mcf = _cycle(events, contact.time, case.MCF / bw)
        _, lcf = _cycle(events, contact.time, case.LCF / bw)
        ax1.plot(pct, mcf, color=colour, ls=style, label=name)
        ax2.plot(pct, lcf, color=colour, ls=style, label=name)
    ax1.set_ylabel("MCF [BW]")
    ax2.set_ylabel("LCF [BW]")
    ax1.legend(fontsize=7, ncol=3)
    return _save(fig, out, fixed_margins=True)


def separation_angle(events, contact, unloading, out: Path) -> Path:
    """Separation angle θ_s per case, degrees."""
    fig, (ax,) = _axes("Separation angle", "θ_s [deg]")
    for name, case in unloading.cases.items():
        colour, style = _CASE_STYLE.get(name, ("gray", "-"))
        pct, theta = _cycle(events, contact.time, np.rad2deg(case.theta_s))
        ax.plot(pct, theta, color=colour, ls=style, label=name)
    ax.legend(fontsize=7, ncol=3)
    return _save(fig, out, fixed_margins=True)


def _last_cycle(control):
    period = control.period_s
    start = control.time[-1] - period
    mask = control.time >= start - 1e-12
    return (control.time[mask] - start) / period * 100.0, mask


def adduction_tracking(control, out: Path) -> Path:
    """Desired and closed-loop knee adduction angle, and the tracking error, over the last cycle."""
    fig, (ax1, ax2) = _axes("Knee adduction angle: desired vs controlled", "", nrows=2)
    pct, mask = _last_cycle(control)
    ax1.plot(pct, np.rad2deg(control.theta_des[mask]), "k--", label="desired")
    ax1.plot(pct, np.rad2deg(control.theta[mask]), "tab:green", label="controlled")
    ax1.set_ylabel("adduction [deg]")
    ax1.legend(fontsize=8)
    ax2.plot(pct, np.rad2deg(control.error[mask]), "tab:red")
    ax2.set_ylabel("error [deg]")
    return _save(fig, out, fixed_margins=True)


def brace_torque(control, out: Path) -> Path:
    """Brace torque before and after saturation, with the saturation level, over the last cycle."""
    fig, (ax,) = _axes("Brace torque", "T_brace [N·m]")
    pct, mask = _last_cycle(control)
    ax.plot(pct, control.torque_command[mask], color="0.6", label="command (before saturation)")
    ax.plot(pct, control.torque[mask], "tab:blue", label="applied")
    for sign in (1, -1):
        ax.axhline(sign * control.t_max_nm, color="tab:red", ls=":", lw=1)
    ax.plot([], [], color="tab:red", ls=":", label=f"±T_max = {control.t_max_nm:g} N·m")
    ax.legend(fontsize=8)
    return _save(fig, out, fixed_margins=True)


def torque_sweep(sweep, out: Path) -> Path:
    """Max and RMS tracking error against the saturation level T_max."""
    fig, ax = _new_figure("torque_sweep")
    order = np.argsort(sweep.t_max_nm)
    t = sweep.t_max_nm[order]
    ax.plot(t, np.rad2deg(sweep.max_abs_error_rad[order]), "o-", label="max |e|")
    ax.plot(t, np.rad2deg(sweep.rms_error_rad[order]), "s-", label="RMS e")
    ax.axhline(sweep.max_error_deg, color="tab:red", ls=":", lw=1, label="acceptance (max)")
    if np.isfinite(sweep.smallest_t_max_nm):
        ax.axvline(sweep.smallest_t_max_nm, color="k", ls="--", lw=1, label=f"smallest T_max {sweep.smallest_t_max_nm:.2f} N·m")
    ax.set_xlabel("T_max [N·m]")
    ax.set_ylabel("tracking error [deg]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Torque saturation sweep")
    return _save(fig, out, fixed_margins=True)


def unloading_per_torque(curve, out: Path) -> Path:
    """Closed-loop medial unloading and lateral overload (BW, second MCF peak) and tracking error against T_max.

    Marks the required torque, half of it (the brace falls short of θ_des and leaves more
    medial load) and the paper's 27.6 N·m.
    """
    fig, (ax1, ax2) = _new_figure("unloading_per_torque")
    ax1.plot(curve.t_max_nm, curve.medial_unloading_bw, "o-", color="tab:blue", ms=3, label="medial unloading")
    ax1.plot(curve.t_max_nm, curve.lateral_overloading_bw, "s--", color="tab:orange", ms=3, label="lateral overload (= medial with the total load conserved)")
    target = curve.target_medial_unloading_n[1] / curve.body_weight_n
    ax1.axhline(target, color="tab:blue", ls=":", lw=1, label=f"θ_des tracked exactly: {target:.2f} BW")
    marks = [(curve.paper_t_max_nm, "tab:red", f"paper {curve.paper_t_max_nm:g} N·m")]
    if np.isfinite(curve.required_t_max_nm):
        marks += [(curve.required_t_max_nm, "k", f"required {curve.required_t_max_nm:.1f} N·m"),
                  (0.5 * curve.required_t_max_nm, "0.5", f"half: {curve.half_required_medial_unloading_bw:.2f} BW")]
    for ax in (ax1, ax2):
        for x, colour, label in marks:
            ax.axvline(x, color=colour, ls="--", lw=1, label=label if ax is ax1 else None)
        ax.grid(alpha=0.3)
    ax1.set_ylabel("at the 2nd MCF peak [BW]")
    ax1.legend(fontsize=7)
    ax1.set_title("Unloading per N·m: closed loop with the knee's contact moment")
    ax2.semilogy(curve.t_max_nm, np.maximum(np.rad2deg(curve.max_abs_error_rad), 1e-4), "o-", ms=3, color="tab:green")
    ax2.set_ylabel("max |e| [deg]")
    ax2.set_xlabel("saturation T_max [N·m]")
    return _save(fig, out, fixed_margins=True)


def figures_for(stages: dict) -> list[tuple[str, callable]]:
    """(file name, draw(path) → path) of every figure for which the stage outputs are present, in order."""
    events = stages["ingest"].events
    figures = []
    if "dynamics" in stages:
        figures.append(("knee_moments.png", lambda out: knee_moments(events, stages["dynamics"], out)))
    if "contact" in stages and "unloading" in stages:
        c, u = stages["contact"], stages["unloading"]
        figures += [("penetration_depth.png", lambda out: penetration(events, c, u, out)),
                    ("compartment_forces.png", lambda out: compartment_forces(events, c, u, out)),
                    ("separation_angle.png", lambda out: separation_angle(events, c, u, out))]
    if "control" in stages:
        figures += [("adduction_tracking.png", lambda out: adduction_tracking(stages["control"], out)),
                    ("brace_torque.png", lambda out: brace_torque(stages["control"], out))]
    if "control_sweep" in stages:
        figures.append(("torque_sweep.png", lambda out: torque_sweep(stages["control_sweep"], out)))
    if "brace_unloading" in stages:
        figures.append(("unloading_per_torque.png", lambda out: unloading_per_torque(stages["brace_unloading"], out)))
    return figures


def plot_all(stages: dict, out_dir: str | Path) -> list[Path]:
    """Every figure for which the stage outputs are present; returns the files written.

    ``stages`` maps stage names to outputs, as in the results file: ``ingest`` (Trial,
    whose ``events`` give the gait cycle), ``dynamics``, ``contact``, ``unloading``,
    ``control``, ``control_sweep``, ``brace_unloading``.
    """
    with _drawing():
        return draw_missing(stages, out_dir, {})


def draw_missing(stages: dict, out_dir: str | Path, drawn: dict[str, Path]) -> list[Path]:
    """Draw the figures of ``stages`` not in ``drawn`` (file name -> path, updated); every
    figure's file, in :func:`figures_for`'s order.

    The run's plotting process calls it as the stages arrive (a figure as soon as its stages
    are computed), within one :func:`_drawing`; each figure is drawn from its own stages
    only, so the files are those of one :func:`plot_all` over the final stages.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = figures_for(stages)
    for name, draw in figures:
        if name not in drawn:
            drawn[name] = draw(out_dir / name)
    return [drawn[name] for name, _ in figures]


def plot_results(path: str | Path, out_dir: str | Path) -> list[Path]:
    """Every figure of a results file written by ``unloader run`` (``unloader plot``)."""
    import h5py

    from pipeline.contact import ContactResult
    from pipeline.control import ControlResult, SweepResult, UnloadingCurve
    from pipeline.dynamics import DynamicsResult
    from pipeline.errors import UnloaderError
    from pipeline.results import read_stage
    from pipeline.trial import Trial
    from pipeline.unloading import UnloadingResult

    kinds = {"ingest": Trial, "dynamics": DynamicsResult, "contact": ContactResult,
             "unloading": UnloadingResult, "control": ControlResult, "control_sweep": SweepResult,
             "brace_unloading": UnloadingCurve}
    try:
        with h5py.File(path, "r") as h5:
            present = [name for name in kinds if name in h5]
    except OSError as exc:
        raise UnloaderError(f"not a readable results file ({exc})", file=path) from None
    if "ingest" not in present:
        raise UnloaderError("results file has no 'ingest' group (not written by unloader run?)", file=path)
    stages = {name: read_stage(path, name, kinds[name]) for name in present}
    return plot_all(stages, out_dir)
