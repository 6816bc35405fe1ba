"""Compare a run's compartment forces with measured (or modelled) ones: RMSE, Pearson r, peak errors.

What researchers do with instrumented-implant and Grand Challenge data: the medial, lateral
and total tibiofemoral forces of a results file (``/contact``: MCF, LCF, F_axial, N) against a
``.sto``/``.mot`` or ``.csv`` with medial/lateral/total columns over time (s) or percent of
the gait cycle, in N or body weights. Everything is compared in BW (``mass ·
STANDARD_GRAVITY`` from the results file) on the measured samples inside the run's window
(the model curve interpolated linearly onto them).

Metrics per compartment (closed forms in tests/contact/test_compare.py):

* ``rmse_bw`` = sqrt(mean((model − measured)²)); ``r`` = Pearson correlation;
* first and second peak: the measured curve's loaded span (samples above ``loaded_fraction``
  of its maximum) is split at its middle; each half's maximum, model and measured found
  separately in that half; ``*_peak_error_bw`` = model peak − measured peak,
  ``*_peak_dt`` = model peak position − measured peak position (s or % cycle).

Computation (:func:`compare_curves`, :func:`compare_forces`) is apart from the I/O
(:func:`read_measured`, :func:`read_run`, :func:`plot_comparison`).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.units import STANDARD_GRAVITY

COMPARTMENTS = ("medial", "lateral", "total")
_NAME_PATTERNS = {
    "medial": re.compile(r"med|mcf", re.I),
    "lateral": re.compile(r"lat|lcf", re.I),
    "total": re.compile(r"tot|axial|resultant|sum", re.I),
}
_PERCENT_X = re.compile(r"percent|pct|%|cycle|gc|stance", re.I)


# --------------------------------------------------------------------------- computation


@dataclass
class CurveMetrics:
    """Agreement of one model curve with one measured curve (BW; x in s or % cycle)."""

    rmse_bw: float
    r: float
    first_peak_error_bw: float
    second_peak_error_bw: float
    first_peak_dt: float
    second_peak_dt: float
    measured_peaks_bw: tuple[float, float]
    model_peaks_bw: tuple[float, float]
    samples: int


def peak_pair(x, y, loaded_fraction: float = 0.2, span=None) -> tuple[int, int]:
    """Indices of the first and second peak of ``y``: maxima of the two halves of its loaded span.

    The span is where ``y`` exceeds ``loaded_fraction · max(y)`` (first to last such sample),
    or ``span = (i0, i1)`` given; it is split at the middle of its x range.

    Example
    -------
    >>> x = np.linspace(0, 1, 101)
    >>> y = np.exp(-((x - 0.25) / 0.08) ** 2) + 0.8 * np.exp(-((x - 0.7) / 0.08) ** 2)
    >>> peak_pair(x, y)
    (25, 70)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if span is None:
        loaded = np.flatnonzero(y > loaded_fraction * np.max(y))
        if len(loaded) == 0:
            raise UnloaderError("the measured curve is never loaded: no peaks to compare")
        span = (int(loaded[0]), int(loaded[-1]))
    i0, i1 = span
    middle = 0.5 * (x[i0] + x[i1])
    first = np.arange(i0, i1 + 1)[x[i0 : i1 + 1] <= middle]
    second = np.arange(i0, i1 + 1)[x[i0 : i1 + 1] > middle]
    if len(second) == 0:
        second = first
    return int(first[np.argmax(y[first])]), int(second[np.argmax(y[second])])


def compare_curves(x, model, measured, loaded_fraction: float = 0.2) -> CurveMetrics:
    """RMSE, Pearson r and the two peak errors of ``model`` against ``measured`` on the same x (BW).

    Example
    -------
    >>> x = np.linspace(0.0, 1.0, 201)
    >>> res = compare_curves(x, np.sin(np.pi * x) + 0.1, np.sin(np.pi * x))
    >>> round(res.rmse_bw, 6), round(res.r, 6)
    (0.1, 1.0)
    """
    x = np.asarray(x, dtype=float)
    a = np.asarray(model, dtype=float)
    b = np.asarray(measured, dtype=float)
    if not (a.shape == b.shape == x.shape) or len(x) < 3:
        raise UnloaderError(f"curves to compare need the same >= 3 samples, got {a.shape}, {b.shape} on {x.shape}")
    loaded = np.flatnonzero(b > loaded_fraction * np.max(b))
    if len(loaded) == 0:
        raise UnloaderError("the measured curve is never loaded: no peaks to compare")
    span = (int(loaded[0]), int(loaded[-1]))
    mb = peak_pair(x, b, span=span)
    ma = peak_pair(x, a, span=span)
    r = float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else float("nan")
    return CurveMetrics(
        rmse_bw=float(np.sqrt(np.mean((a - b) ** 2))),
        r=r,
        first_peak_error_bw=float(a[ma[0]] - b[mb[0]]),
        second_peak_error_bw=float(a[ma[1]] - b[mb[1]]),
        first_peak_dt=float(x[ma[0]] - x[mb[0]]),
        second_peak_dt=float(x[ma[1]] - x[mb[1]]),
        measured_peaks_bw=(float(b[mb[0]]), float(b[mb[1]])),
        model_peaks_bw=(float(a[ma[0]]), float(a[ma[1]])),
        samples=len(x),
    )


@dataclass
class Comparison:
    """Model vs measured compartment forces on the measured samples (BW), with the metrics."""

    x: np.ndarray
    x_kind: str  # "time" (s) or "percent" (% gait cycle)
    model: dict[str, np.ndarray]
    measured: dict[str, np.ndarray]
    metrics: dict[str, CurveMetrics]
    notes: list[str] = field(default_factory=list)


def compare_forces(model_x, model_curves: dict, measured_x, measured_curves: dict, loaded_fraction: float = 0.2,
                   x_kind: str = "time") -> Comparison:
    """Every compartment present in both: the model interpolated onto the measured x inside its range.

    Curves in BW; ``model_x`` and ``measured_x`` in the same unit (s, or % cycle).

    Example
    -------
    >>> x = np.linspace(0, 1, 51)
    >>> c = compare_forces(x, {"medial": 2 * np.sin(np.pi * x)}, x, {"medial": np.sin(np.pi * x)})
    >>> round(c.metrics["medial"].first_peak_error_bw, 6)  # 2 sin − sin peaks at 1 BW above
    1.0
    """
    mx = np.asarray(model_x, dtype=float)
    sx = np.asarray(measured_x, dtype=float)
    inside = (sx >= mx.min()) & (sx <= mx.max())
    if inside.sum() < 3:
        raise UnloaderError(
            f"the measured curve ({sx.min():g}-{sx.max():g}) and the run ({mx.min():g}-{mx.max():g}) "
            f"overlap in fewer than 3 samples: check the time base (s or % gait cycle)"
        )
    common = [k for k in COMPARTMENTS if k in model_curves and k in measured_curves]
    if not common:
        raise UnloaderError("no compartment (medial, lateral, total) is in both the run and the measured file")
    x = sx[inside]
    model = {k: np.interp(x, mx, np.asarray(model_curves[k], dtype=float)) for k in common}
    measured = {k: np.asarray(measured_curves[k], dtype=float)[inside] for k in common}
    metrics = {k: compare_curves(x, model[k], measured[k], loaded_fraction) for k in common}
    notes = [] if inside.all() else [f"{int((~inside).sum())} measured samples outside the run's window were left out"]
    return Comparison(x, x_kind, model, measured, metrics, notes)


def percent_of_cycle(time, cycle_start: float, cycle_end: float) -> np.ndarray:
    """Time (s) as % of the gait cycle from heel strike ``cycle_start`` to the next, ``cycle_end`` (s)."""
    if not cycle_end > cycle_start:
        raise UnloaderError(f"the gait cycle needs cycle_end > cycle_start, got {cycle_start}-{cycle_end} s")
    return 100.0 * (np.asarray(time, dtype=float) - cycle_start) / (cycle_end - cycle_start)


# --------------------------------------------------------------------------- I/O


@dataclass
class MeasuredForces:
    """Compartment forces read from a file: x (s or % cycle) and curves, with what was detected."""

    x: np.ndarray
    x_kind: str
    curves: dict[str, np.ndarray]
    unit: str  # "N" or "BW"
    columns: dict[str, str]
    path: Path | None = None


def _read_table(path: Path) -> tuple[list[str], np.ndarray]:
    """Column names and numbers of an OpenSim storage (after ``endheader``) or a CSV file."""
    try:
        text = path.read_text(errors="replace")
    except OSError as error:
        raise UnloaderError(f"cannot read: {error.strerror}", file=path) from None
    lines = text.splitlines()
    start = 0
    for i, line in enumerate(lines):
        if line.strip().lower() == "endheader":
            start = i + 1
            break
    rows = [(n + 1, line) for n, line in enumerate(lines) if n >= start and line.strip() and not line.lstrip().startswith("#")]
    if len(rows) < 2:
        raise UnloaderError("no column line and data rows", file=path)
    header = rows[0][1]
    delimiter = next((d for d in ("\t", ",", ";") if d in header), None)
    split = (lambda s: next(csv.reader([s], delimiter=delimiter))) if delimiter else str.split
    names = [c.strip() for c in split(header)]
    data = []
    for number, line in rows[1:]:
        cells = [c.strip() for c in split(line)]
        while cells and cells[-1] == "" and len(cells) > len(names):
            cells.pop()
        if len(cells) != len(names):
            raise UnloaderError(f"{len(cells)} values where the column line has {len(names)}", file=path, line=number)
        try:
            data.append([float(c) for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_number(c))
            raise UnloaderError(f"not a number: {bad!r}", file=path, line=number) from None
    return names, np.asarray(data, dtype=float)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _unit_of(name: str) -> str | None:
    low = name.lower()
    if "%bw" in low or "pctbw" in low or "percent_bw" in low:
        return "%BW"
    if re.search(r"(^|[^a-z])bw([^a-z]|$)", low):
        return "BW"
    if re.search(r"(_n$|\(n\)|\[n\]|\bn$|newton)", low):
        return "N"
    return None


def parse_columns(spec: str | None) -> dict[str, str]:
    """``"medial=MCF,lateral=LCF,total=F,x=time"`` into a dict (keys medial, lateral, total, x)."""
    if not spec:
        return {}
    out = {}
    for item in spec.split(","):
        key, sep, value = item.partition("=")
        key = key.strip().lower()
        if not sep or key not in (*COMPARTMENTS, "x"):
            raise UnloaderError(f"--columns takes medial=NAME,lateral=NAME,total=NAME,x=NAME; not {item!r}")
        out[key] = value.strip()
    return out


def read_measured(path, columns: dict[str, str] | None = None, unit: str | None = None, x_kind: str | None = None) -> MeasuredForces:
    """Measured medial/lateral/total forces from a ``.sto``/``.mot`` or ``.csv``.

    Columns: given (``columns``: compartment → name, ``x`` → the abscissa) or found by name
    (medial: ``med``/``mcf``; lateral: ``lat``/``lcf``; total: ``tot``/``axial``/``resultant``/``sum``;
    x: the first column). x is % gait cycle when its name says so (``percent``, ``%``,
    ``cycle``, ``gc``) or ``x_kind = "percent"``, else time in s. Unit: ``unit`` ("N", "BW",
    "%BW"), else from the column names (``_N``, ``(BW)``, ``%BW``), else "BW" if every value is
    below 20 and "N" otherwise (the detection is recorded in ``columns['unit']``).
    """
    path = Path(path)
    if path.suffix.lower() not in (".sto", ".mot", ".csv", ".txt"):
        raise UnloaderError("measured forces must be a .sto, .mot or .csv file", file=path)
    names, data = _read_table(path)
    chosen = dict(columns or {})
    for key, name in chosen.items():
        if name not in names:
            raise UnloaderError(f"no column {name!r} for {key} (columns: {', '.join(names)})", file=path)
    x_name = chosen.pop("x", names[0])
    found = {}
    for key in COMPARTMENTS:
        if key in chosen:
            found[key] = chosen[key]
            continue
        matches = [n for n in names if n != x_name and _NAME_PATTERNS[key].search(n)
                   and not any(_NAME_PATTERNS[o].search(n) for o in COMPARTMENTS if o != key)]
        if len(matches) > 1:
            raise UnloaderError(f"several {key} columns ({', '.join(matches)}): choose one with --columns {key}=NAME", file=path)
        if matches:
            found[key] = matches[0]
    if not found:
        raise UnloaderError(
            f"no medial, lateral or total column among {', '.join(names)}: name them with "
            "--columns medial=NAME,lateral=NAME,total=NAME", file=path)
    kind = x_kind or ("percent" if _PERCENT_X.search(x_name) else "time")
    if kind not in ("time", "percent"):
        raise UnloaderError(f"x must be 'time' or 'percent', not {kind!r}")
    x = data[:, names.index(x_name)]
    if np.any(np.diff(x) <= 0):
        raise UnloaderError(f"column {x_name!r} must increase strictly", file=path)
    curves = {k: data[:, names.index(n)] for k, n in found.items()}
    units = {_unit_of(n) for n in found.values()} - {None}
    if unit is not None:
        detected, how = unit, "declared"
    elif len(units) == 1:
        detected, how = units.pop(), "from the column names"
    elif len(units) > 1:
        raise UnloaderError(f"the columns mix units {sorted(units)}: declare one with --unit", file=path)
    else:
        peak = max(float(np.nanmax(np.abs(c))) for c in curves.values())
        detected, how = ("BW" if peak < 20 else "N"), f"assumed from the values (peak {peak:.3g})"
    if detected not in ("N", "BW", "%BW"):
        raise UnloaderError(f"unit must be N, BW or %BW, not {detected!r}")
    if detected == "%BW":
        curves = {k: v / 100.0 for k, v in curves.items()}
        detected = "BW"
    found = {**found, "x": x_name, "unit": f"{detected} ({how})"}
    return MeasuredForces(x, kind, curves, detected, found, path)


@dataclass
class RunForces:
    """A run's compartment forces (N) on its time (s), the subject's mass and gait cycle."""

    time: np.ndarray
    curves: dict[str, np.ndarray]
    mass_kg: float
    cycle_start: float | None
    cycle_end: float | None


def read_run(path) -> RunForces:
    """MCF, LCF and their sum (N), mass and gait cycle of a results file written by ``unloader run``.

    The total is MCF + LCF, what an instrumented tibial tray measures: at condylar lift-off it
    exceeds F_axial by the collateral tissue's tension, which the loaded condyle carries too.
    """
    import h5py

    path = Path(path)
    try:
        with h5py.File(path, "r") as h5:
            contact, ingest = h5["contact"], h5["ingest"]
            events = ingest["events"].attrs if "events" in ingest else {}
            return RunForces(
                time=contact["time"][:],
                curves={"medial": contact["MCF"][:], "lateral": contact["LCF"][:], "total": contact["MCF"][:] + contact["LCF"][:]},
                mass_kg=float(ingest.attrs["subject_mass"]),
                cycle_start=float(events["cycle_start"]) if "cycle_start" in events else None,
                cycle_end=float(events["cycle_end"]) if "cycle_end" in events else None,
            )
    except (OSError, KeyError) as error:
        raise UnloaderError(f"not a complete results file of `unloader run` ({error})", file=path) from None


def compare_run(run: RunForces, measured: MeasuredForces, loaded_fraction: float = 0.2) -> Comparison:
    """The run against the measured curves, both in BW, on the measured x (s or % cycle)."""
    weight = run.mass_kg * STANDARD_GRAVITY
    model = {k: v / weight for k, v in run.curves.items()}
    meas = measured.curves if measured.unit == "BW" else {k: v / weight for k, v in measured.curves.items()}
    x = run.time
    if measured.x_kind == "percent":
        if run.cycle_start is None or run.cycle_end is None:
            raise UnloaderError("the measured curve is over % gait cycle but the results file has no gait cycle")
        x = percent_of_cycle(run.time, run.cycle_start, run.cycle_end)
    out = compare_forces(x, model, measured.x, meas, loaded_fraction, measured.x_kind)
    out.notes.insert(0, f"measured columns {measured.columns}")
    return out


def format_comparison(c: Comparison) -> str:
    """A plain-text table of the metrics."""
    dx = "s" if c.x_kind == "time" else "% cycle"
    lines = [f"{'':8s} {'RMSE [BW]':>10s} {'r':>7s} {'1st peak err [BW]':>18s} {'2nd peak err [BW]':>18s} "
             f"{'1st dt [' + dx + ']':>14s} {'2nd dt [' + dx + ']':>14s} {'measured peaks [BW]':>20s}"]
    for k, m in c.metrics.items():
        lines.append(f"{k:8s} {m.rmse_bw:10.3f} {m.r:7.3f} {m.first_peak_error_bw:18.3f} {m.second_peak_error_bw:18.3f} "
                     f"{m.first_peak_dt:14.3g} {m.second_peak_dt:14.3g} {m.measured_peaks_bw[0]:9.2f} {m.measured_peaks_bw[1]:9.2f}")
    return "\n".join(lines + [f"note: {n}" for n in c.notes])


def plot_comparison(c: Comparison, path) -> Path:
    """One panel per compartment, model and measured (BW), written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.files import publish, temporary_beside

    path = Path(path)
    fig, axes = plt.subplots(1, len(c.metrics), figsize=(4.2 * len(c.metrics), 3.4), squeeze=False)
    for ax, (k, m) in zip(axes[0], c.metrics.items()):
        ax.plot(c.x, c.measured[k], "k-", label="measured")
        ax.plot(c.x, c.model[k], "C0--", label="unloader")
        ax.set_title(f"{k}: RMSE {m.rmse_bw:.2f} BW, r {m.r:.2f}")
        ax.set_xlabel("time [s]" if c.x_kind == "time" else "gait cycle [%]")
        ax.set_ylabel("force [BW]")
        ax.legend(frameon=False)
    fig.tight_layout()
    tmp = temporary_beside(path)
    fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    publish(tmp, path)
    return path
