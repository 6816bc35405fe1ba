"""Compare a run's compartment forces with measured (or modelled) ones: RMSE, Pearson r, peak errors.

What researchers do with instrumented-implant and Grand Challenge data: the medial, lateral
and total tibiofemoral forces of a results file (``/contact``: MCF, LCF, MCF + LCF, N) against a
``.sto``/``.mot`` or ``.csv`` with medial/lateral/total columns over time (s) or the gait cycle
(% or 0-1), in N, kN, lbf, kgf, BW or %BW. Everything is compared in BW (``mass ·
STANDARD_GRAVITY`` from the results file) on the measured samples inside the run's gait
cycle (heel strike to heel strike of the braced foot, ``ingest/events``; or its stance, or
the whole analysed window: ``over``), the model curve interpolated linearly onto them;
docs/compare.md says how a file is read.

Metrics per compartment (closed forms in tests/contact/test_compare.py and test_compare_cycle.py):

* ``rmse_bw`` = sqrt(mean((model − measured)²)); ``r`` = Pearson correlation;
* first and second peak: the highest prominent local maximum in the first and in the second
  half of the run's stance (heel strike to toe off), the same halves for model and measured
  (:func:`peak_pair`); ``*_peak_error_bw`` = model peak − measured peak,
  ``*_peak_dt`` = model peak position − measured peak position (s or % cycle).

Reading (tests/contact/test_compare_inputs.py, test_compare_refusals.py): units from labels or,
without any, the one reading plausible for the run's body weight (BW over kN, with a note naming
the kN reading; refused when two others are plausible); a medial and a lateral column summing to 100 (shares of the total in
%) refused; dropouts (NaN, blank) left out per compartment; a measured x not on the run's
(fractions, ms, a clock starting at 0 that does not span the cycle on the trial's clock)
converted or refused, never compared silently; a folder or a non-HDF5 file given as the results
refused in one line (:func:`read_run`).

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


def peak_pair(x, y, loaded_fraction: float = 0.2, span=None, stance=None) -> tuple[int, int]:
    """Indices of the first and second peak of ``y``: the highest local maxima of the two halves of stance.

    ``stance = (heel strike, toe off)`` in the units of ``x`` (s, % cycle or % stance): the first
    peak is the highest local maximum in its first half (loading response, mid-stance), the
    second in its second half (terminal stance): the two stance peaks in-vivo studies report.
    A local maximum counts when its prominence is at least 10 % of the curve's
    range (:func:`pipeline.load_shift.stance_peaks`, the unloading stage's rule: noise and the
    rising flank of the other peak at the middle of stance are not peaks); a half without one gives its maximum. An empty half (no
    sample of ``x`` in it) gives -1.

    Without ``stance`` (a curve with no gait events), the halves are those of ``y``'s loaded
    span: where ``y`` exceeds ``loaded_fraction · max(y)`` (first to last such sample), or
    ``span = (i0, i1)`` given; wrong when swing or heel strike carry more than that fraction.

    Example
    -------
    >>> x = np.linspace(0, 1, 101)
    >>> y = np.exp(-((x - 0.25) / 0.08) ** 2) + 0.8 * np.exp(-((x - 0.7) / 0.08) ** 2)
    >>> peak_pair(x, y)
    (25, 70)

    A gait cycle (0-1) with stance 0-0.6, peaks at 0.15 and 0.45 and 0.3 in swing: the loaded
    span is the whole cycle, its middle 0.5, and its "second peak" the shoulder at 0.51.

    >>> y = np.exp(-((x - 0.15) / 0.06) ** 2) + 0.9 * np.exp(-((x - 0.45) / 0.06) ** 2) + 0.3
    >>> peak_pair(x, y), peak_pair(x, y, stance=(0.0, 0.6))
    ((15, 51), (15, 45))

    A first peak lower than the rising flank of the second at the middle of stance is still the
    first peak (a local maximum), not the flank's end:

    >>> y = 0.6 * np.exp(-((x - 0.12) / 0.05) ** 2) + 1.0 * np.exp(-((x - 0.40) / 0.08) ** 2)
    >>> peak_pair(x, y, stance=(0.0, 0.6))
    (12, 40)
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if stance is not None:
        from pipeline.load_shift import stance_peaks

        return stance_peaks(x, y, stance)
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


def compare_curves(x, model, measured, loaded_fraction: float = 0.2, stance=None) -> CurveMetrics:
    """RMSE, Pearson r and the two peak errors of ``model`` against ``measured`` on the same x (BW).

    Peaks (:func:`peak_pair`): with ``stance = (heel strike, toe off)`` (x units) each curve's
    maxima over the first and the second half of stance, the same halves for both; without it the
    halves of the measured curve's loaded span. A half without samples gives NaN peaks.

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
    if stance is None:
        loaded = np.flatnonzero(b > loaded_fraction * np.max(b))
        if len(loaded) == 0:
            raise UnloaderError("the measured curve is never loaded: no peaks to compare")
        span = (int(loaded[0]), int(loaded[-1]))
        mb, ma = peak_pair(x, b, span=span), peak_pair(x, a, span=span)
    else:
        mb, ma = peak_pair(x, b, stance=stance), peak_pair(x, a, stance=stance)

    def at(values, i):
        return float(values[i]) if i >= 0 else float("nan")

    r = pearson(a, b)
    return CurveMetrics(
        rmse_bw=float(np.sqrt(np.mean((a - b) ** 2))),
        r=r,
        first_peak_error_bw=at(a, ma[0]) - at(b, mb[0]),
        second_peak_error_bw=at(a, ma[1]) - at(b, mb[1]),
        first_peak_dt=at(x, ma[0]) - at(x, mb[0]),
        second_peak_dt=at(x, ma[1]) - at(x, mb[1]),
        measured_peaks_bw=(at(b, mb[0]), at(b, mb[1])),
        model_peaks_bw=(at(a, ma[0]), at(a, ma[1])),
        samples=len(x),
    )


@dataclass
class Comparison:
    """Model vs measured compartment forces on the measured samples (BW), with the metrics.

    ``over`` names the part of the run scored ("gait cycle", "stance", "window": :data:`OVER`);
    ``stance`` is the (heel strike, toe off) the peaks are taken in, x units (None: loaded span).
    """

    x: np.ndarray
    x_kind: str  # "time" (s), "percent" (% gait cycle) or "stance" (% stance)
    model: dict[str, np.ndarray]
    measured: dict[str, np.ndarray]
    metrics: dict[str, CurveMetrics]
    notes: list[str] = field(default_factory=list)
    over: str = "window"
    stance: tuple[float, float] | None = None


def compare_forces(model_x, model_curves: dict, measured_x, measured_curves: dict, loaded_fraction: float = 0.2,
                   x_kind: str = "time", min_fraction: float = 0.5, scored=None, over: str = "window",
                   stance=None) -> Comparison:
    """Every compartment present in both: the model interpolated onto the measured x inside its range.

    Curves in BW; ``model_x`` and ``measured_x`` in the same unit (s, or % cycle). Only the
    measured samples inside the run and inside ``scored = (x0, x1)`` (the part of the cycle
    named ``over``; None: all) are compared; notes count those left out. ``stance`` (heel
    strike, toe off; x units) places the peaks (:func:`compare_curves`). A NaN in a measured
    curve is a missing sample (a telemetry dropout): each compartment is compared on its own
    samples with a number, refused when fewer than ``min_fraction`` of them are left.

    Example
    -------
    >>> x = np.linspace(0, 1, 51)
    >>> c = compare_forces(x, {"medial": 2 * np.sin(np.pi * x)}, x, {"medial": np.sin(np.pi * x)})
    >>> round(c.metrics["medial"].first_peak_error_bw, 6)  # 2 sin − sin peaks at 1 BW above
    1.0
    """
    mx = np.asarray(model_x, dtype=float)
    sx = np.asarray(measured_x, dtype=float)
    in_run = (sx >= mx.min()) & (sx <= mx.max())
    in_scored = np.ones_like(in_run) if scored is None else (sx >= scored[0]) & (sx <= scored[1])
    inside = in_run & in_scored
    if inside.sum() < 3:
        where = "the run" if scored is None else f"the run's {over} ({scored[0]:.4g}-{scored[1]:.4g})"
        raise UnloaderError(
            f"the measured curve ({sx.min():g}-{sx.max():g}) and {where} (run {mx.min():g}-{mx.max():g}) "
            f"overlap in fewer than 3 samples: check the time base (s or % gait cycle)"
        )
    common = [k for k in COMPARTMENTS if k in model_curves and k in measured_curves]
    if not common:
        raise UnloaderError("no compartment (medial, lateral, total) is in both the run and the measured file")
    x = sx[inside]
    model = {k: np.interp(x, mx, np.asarray(model_curves[k], dtype=float)) for k in common}
    measured = {k: np.asarray(measured_curves[k], dtype=float)[inside] for k in common}
    notes = []
    if not in_scored.all():
        notes.append(f"{int((~in_scored).sum())} of {len(sx)} measured samples outside the run's {over} "
                     f"({scored[0]:.4g}-{scored[1]:.4g} {X_UNITS[x_kind]}) were left out (--over chooses what is scored)")
    if not in_run[in_scored].all():
        left_out = int((~in_run & in_scored).sum())
        notes.append(f"{left_out} measured sample{'s' if left_out != 1 else ''} outside the run's window were left out"
                     if left_out != 1 else "1 measured sample outside the run's window was left out")
    metrics = {}
    for k in common:
        ok = np.isfinite(measured[k])
        if ok.sum() < max(3, min_fraction * len(x)):
            raise UnloaderError(
                f"the measured {k} curve has numbers in {int(ok.sum())} of its {len(x)} samples in the run's {over}: "
                f"too few to compare (at least {100 * min_fraction:.0f} % are needed)")
        if not np.max(measured[k][ok]) > 0:
            raise UnloaderError(f"the measured {k} curve is never loaded in the run's {over}: no peaks to compare")
        if not ok.all():
            widest = float(np.max(np.diff(x[ok]))) if ok.sum() > 1 else 0.0
            notes.append(f"{k}: compared on the {int(ok.sum())} of {len(x)} samples with a number "
                         f"(widest interval without one {widest:.3g} {X_UNITS[x_kind]})")
        metrics[k] = compare_curves(x[ok], model[k][ok], measured[k][ok], loaded_fraction, stance)
        if stance is not None and not all(np.isfinite(metrics[k].measured_peaks_bw)):
            notes.append(f"{k}: no measured sample in a half of the run's stance ({stance[0]:.4g}-{stance[1]:.4g} "
                         f"{X_UNITS[x_kind]}): that peak is NaN")
    return Comparison(x, x_kind, model, measured, metrics, notes, over, stance)


X_UNITS = {"time": "s", "percent": "% cycle", "stance": "% stance"}


def percent_of_cycle(time, cycle_start: float, cycle_end: float) -> np.ndarray:
    """Time (s) as % of the gait cycle from heel strike ``cycle_start`` to the next, ``cycle_end`` (s)."""
    if not cycle_end > cycle_start:
        raise UnloaderError(f"the gait cycle needs cycle_end > cycle_start, got {cycle_start}-{cycle_end} s")
    return 100.0 * (np.asarray(time, dtype=float) - cycle_start) / (cycle_end - cycle_start)


# --------------------------------------------------------------------------- I/O


LBF_N = 4.4482216152605  # N per pound-force (exact: 0.45359237 kg · 9.80665 m/s²)

# unit → (family, factor): a value v in the unit is v·factor newtons (family "N") or body weights ("BW")
FORCE_UNITS = {
    "N": ("N", 1.0),
    "kN": ("N", 1000.0),
    "lbf": ("N", LBF_N),
    "kgf": ("N", STANDARD_GRAVITY),
    "BW": ("BW", 1.0),
    "%BW": ("BW", 0.01),
}
# labels as written in files (lower case, without spaces, '_', '-', '.') → unit
_FORCE_LABELS = {
    **dict.fromkeys(("n", "newton", "newtons"), "N"),
    **dict.fromkeys(("kn", "kilonewton", "kilonewtons"), "kN"),
    **dict.fromkeys(("lbf", "lb", "lbs", "pound", "pounds", "poundforce"), "lbf"),
    **dict.fromkeys(("kgf", "kg", "kp", "kilopond", "kilogramforce"), "kgf"),
    **dict.fromkeys(("bw", "xbw", "×bw", "*bw", "timesbw", "bodyweight", "bodyweights", "bws"), "BW"),
    **dict.fromkeys(("%bw", "pctbw", "percbw", "percentbw", "%bodyweight", "percentbodyweight", "%"), "%BW"),
}
# labels of the abscissa → its kind: seconds, milliseconds, % of the gait cycle, fraction of it
_X_LABELS = {
    **dict.fromkeys(("s", "sec", "secs", "second", "seconds"), "s"),
    **dict.fromkeys(("ms", "msec", "millisecond", "milliseconds"), "ms"),
    **dict.fromkeys(("%", "%gc", "%cycle", "%gaitcycle", "%stride", "pct", "percent", "%ofgaitcycle", "gc%"), "percent"),
    **dict.fromkeys(("fraction", "frac", "01", "0to1"), "fraction"),
    **dict.fromkeys(("%stance", "%st", "stance%"), "stance"),
}
# words in brackets that are not units: ignored (anything else in brackets must be a unit)
_NOT_UNITS = {"mean", "avg", "average", "median", "filtered", "raw", "measured", "model", "predicted",
              "left", "right", "l", "r", "invivo", "implant", "tibial", "knee"}
# names of columns that are not the compartment forces themselves
_NOT_FORCE = {"sd", "std", "stdev", "stddev", "se", "sem", "ci", "var", "min", "max", "lower", "upper",
              "moment", "moments", "torque", "mx", "my", "mz", "time", "grf", "ground", "cop", "plate"}
# a walking knee's peak tibiofemoral forces (BW): total 1-6 (in vivo 2-3.5, models up to 4.5),
# each compartment up to the total; used only to read a file without unit labels
PLAUSIBLE_PEAK_BW = {"total": (1.0, 6.0), "medial": (0.5, 5.0), "lateral": (0.05, 3.5)}
GUESSED_UNITS = ("BW", "%BW", "N", "lbf")  # assumed when the only plausible reading; kgf is read from labels only
# kN is never assumed either, but a plausible kN reading makes an unlabelled file ambiguous: for a ~70 kg
# subject 1 kN = 1.46 BW, so a file in kN and one in BW both give a walking knee's peaks
CHECKED_UNITS = (*GUESSED_UNITS, "kN")
_MASS_RANGE_KG = (30.0, 200.0)  # body mass range assumed when the run's is not known
_MISSING = {"", "na", "n/a", "#n/a", "nan", "null", "none", "-", "--"}
_ACCEPTED = "N, kN, lbf, kgf (or kg), BW, %BW"


def _label_key(label: str) -> str:
    return re.sub(r"[\s_\-.]", "", label.lower())


def _tokens(name: str) -> list[str]:
    """Lower-case words of a column name: split at non-letters and at camelCase (``Fmed`` → f, med)."""
    plain = [t for t in re.split(r"[^a-z0-9%]+", name.lower()) if t]
    camel = [t.lower() for t in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", name)]
    words = plain + [t for t in camel if t not in plain]
    return words + [w[1:] for w in words if w.startswith("f") and len(w) > 3]  # Fmed, Flat, Ftot


def split_label(name: str, labels: dict[str, str]) -> tuple[str, str | None, str | None]:
    """A column name's base, its unit label as written and the unit it means (None: no label).

    A label is what is in trailing brackets (``medial (kN)``, ``MCF [%BW]``; must then be a
    unit of ``labels`` or a word of ``_NOT_UNITS``, else refused by the caller) or a last word
    after ``_`` or a space that is one (``MCF_N``, ``medial %BW``, ``time_ms``).

    Example
    -------
    >>> split_label("medial (kN)", _FORCE_LABELS), split_label("Fz_medial", _FORCE_LABELS)
    (('medial', 'kN', 'kN'), ('Fz_medial', None, None))
    """
    bracket = re.match(r"^(.*?)[\s_]*[\(\[\{]([^\)\]\}]*)[\)\]\}]\s*$", name)
    if bracket:
        base, label = bracket.group(1).strip(), bracket.group(2).strip()
        key = _label_key(label)
        if key in _NOT_UNITS:
            return base, None, None
        return base, label, labels.get(key, "?")
    word = re.match(r"^(.+?)[\s_]+(\S+)$", name)
    if word and _label_key(word.group(2)) in labels:
        return word.group(1).strip(), word.group(2), labels[_label_key(word.group(2))]
    return name.strip(), None, None


def _float_cell(cell: str, decimal_comma: bool) -> float:
    text = cell.strip()
    if text.lower() in _MISSING:
        return float("nan")
    if decimal_comma:
        text = text.replace(",", ".")
    return float(text)


@dataclass
class Table:
    """A measured file's columns: names, numbers (NaN where blank), the line of each row, its units row."""

    names: list[str]
    data: np.ndarray
    lines: list[int]
    units_row: list[str] | None = None
    header_unit: str | None = None
    notes: list[str] = field(default_factory=list)
    by_position: bool = False  # no column line: names are "1", "2", ...


def _header_unit(lines: list[str], path: Path) -> str | None:
    """A force unit stated in an OpenSim storage header (``units=N``, or 'S.I. units ... Newtons')."""
    for number, line in enumerate(lines, start=1):
        m = re.match(r"^\s*(?:force_?)?units?\s*[=:]\s*(.+?)\s*$", line, re.I)
        if m:
            unit = _FORCE_LABELS.get(_label_key(m.group(1)))
            if unit is None and "newton" not in m.group(1).lower():
                raise UnloaderError(f"header unit {m.group(1)!r} is not one I read ({_ACCEPTED})", file=path, line=number)
            return unit or "N"
        if re.search(r"S\.?I\.? units.*newton", line, re.I):
            return "N"
    return None


def read_table(path: Path) -> Table:
    """Column names and numbers of an OpenSim storage (after ``endheader``) or a CSV/TSV file.

    Delimiter: tab, comma, semicolon or white space, from the column line; with ``;`` or tabs a
    decimal comma (``0,5``) is read as a point. Blank cells and NA/NaN/null/- are NaN (telemetry
    dropouts), anything else that is not a number is refused with its line and column. A row of
    words right under the column line is a units row.
    """
    try:
        text = path.read_text(errors="replace")
    except OSError as error:
        raise UnloaderError(f"cannot read: {error.strerror}", file=path) from None
    lines = text.lstrip("\ufeff").splitlines()
    start, header_unit = 0, None
    for i, line in enumerate(lines):
        if line.strip().lower() == "endheader":
            start = i + 1
            header_unit = _header_unit(lines[:i], path)
            break
    rows = [(n + 1, line) for n, line in enumerate(lines) if n >= start and line.strip() and not line.lstrip().startswith("#")]
    if len(rows) < 2:
        raise UnloaderError("no column line and data rows", file=path)
    first_data = next((i for i, (_, line) in enumerate(rows) if _is_numeric_row(line)), None)
    if first_data is None:
        raise UnloaderError("no data rows (lines of numbers)", file=path)
    notes = []
    if first_data == 0:  # no column line: columns named by position, usable with --columns x=1,medial=2
        header_at, units_at = None, None
        header = rows[0][1]
    else:
        header_at, units_at = first_data - 1, None
        if first_data >= 2 and _looks_like_units(rows[first_data - 1][1], rows[first_data - 2][1]):
            header_at, units_at = first_data - 2, first_data - 1
        header = rows[header_at][1]
        if header_at:
            notes.append(f"{header_at} line(s) before the column line (line {rows[header_at][0]}) skipped")
    delimiter = _delimiter(header)
    split = _splitter(delimiter)
    if header_at is None:
        names = [str(i + 1) for i in range(len(split(header)))]
    else:
        names = [c.strip() for c in split(header)]
    units_row = [c.strip() for c in split(rows[units_at][1])] if units_at is not None else None
    body = rows[first_data:]
    decimal_comma = delimiter in ("\t", ";") and any(re.fullmatch(r"[+-]?\d+,\d*([eE][+-]?\d+)?", c.strip())
                                                      for _, line in body[:5] for c in split(line))
    data, numbers = [], []
    for number, line in body:
        cells = [c.strip() for c in split(line)]
        while cells and cells[-1] == "" and len(cells) > len(names):
            cells.pop()
        if len(cells) != len(names):
            raise UnloaderError(f"{len(cells)} values where the column line has {len(names)}", file=path, line=number)
        row = []
        for name, cell in zip(names, cells):
            try:
                row.append(_float_cell(cell, decimal_comma))
            except ValueError:
                raise UnloaderError(f"not a number: {cell!r}", file=path, line=number, column=name) from None
        data.append(row)
        numbers.append(number)
    if decimal_comma:
        notes.append("decimal commas read as points")
    return Table(names, np.asarray(data, dtype=float), numbers, units_row, header_unit, notes, header_at is None)


def _delimiter(line: str) -> str | None:
    return next((d for d in ("\t", ",", ";") if d in line), None)


def _is_numeric_row(line: str) -> bool:
    """A line of numbers (blank/NaN cells allowed; decimal commas too; each may be quoted, ``"1.25"``,
    as csv's QUOTE_ALL writes them)."""
    tokens = [t.strip('"') for t in re.split(r"[\s,;]+", line.strip()) if t]
    return any(_is_number(t) for t in tokens) and all(_is_number(t) or t.lower() in _MISSING for t in tokens)


def _splitter(delimiter: str | None):
    """A line's cells as the csv module reads them (quotes removed) for a delimiter; runs of white space
    (quoted cells unquoted) without one."""
    if delimiter:
        return lambda s: next(csv.reader([s], delimiter=delimiter))
    return lambda s: next(csv.reader([s.strip()], delimiter=" ", skipinitialspace=True)) if '"' in s else s.split()


def _looks_like_units(line: str, above: str) -> bool:
    """A row under the column line with as many cells, one of them a unit we know, none a force's name."""
    split = _splitter(_delimiter(above))
    cells, names = [c.strip() for c in split(line)], split(above)
    if len(cells) != len(names):
        return False
    known = [c for c in cells if _label_key(c.strip("()[]{} ")) in _FORCE_LABELS or _label_key(c.strip("()[]{} ")) in _X_LABELS]
    return bool(known) and not any(c and _compartment_of(c) for c in cells)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _unit_of(name: str) -> str | None:
    """The force unit a column name's label states (``MCF_N`` → N, ``medial (kN)`` → kN), or None."""
    unit = split_label(name, _FORCE_LABELS)[2]
    return None if unit == "?" else unit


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


# how strongly a name says "total": explicit total > axial component > resultant
_TOTAL_WORDS = {
    3: {"total", "tot", "sum", "tcf", "ftot", "ktot"},
    2: {"axial", "fz", "compressive", "compression", "tibiofemoral", "kcf", "jcf", "contact", "tf"},
    1: {"resultant", "fres", "magnitude"},
}
_TOTAL_ALONE = {("f",), ("fr",), ("f", "res"), ("res",)}  # rank 1 only as the whole name


def _compartment_of(name: str) -> tuple[str, int] | None:
    """Which compartment a column name says (with a rank for total names), or None.

    medial: a word starting ``med``, ``MCF``/``MKCF`` anywhere, the word ``MF``; lateral: ``lat``,
    ``LCF``/``LKCF``, ``LF``; total: see
    ``_TOTAL_WORDS`` (TCF, Fz, axial, F_res, ...). A name saying two is none of them.
    """
    words = _tokens(name)
    compact = re.sub(r"[^a-z]", "", name.lower())
    if set(words) & _NOT_FORCE:
        return None
    medial = any(w.startswith("med") and w != "median" for w in words) or "mcf" in compact or "mkcf" in compact or "mf" in words
    lateral = any(w.startswith("lat") for w in words) or "lcf" in compact or "lkcf" in compact or "lf" in words
    if medial and not lateral:
        return "medial", 0
    if lateral and not medial:
        return "lateral", 0
    if medial or lateral:
        return None
    rank = max((r for r, ws in _TOTAL_WORDS.items() if set(words) & ws or (r == 3 and "tcf" in compact)), default=0)
    plain = tuple(t for t in re.split(r"[^a-z0-9%]+", name.lower()) if t)
    rank = rank or (1 if plain in _TOTAL_ALONE else 0)
    return ("total", rank) if rank else None


def _side_of(name: str) -> str | None:
    words = set(_tokens(name))
    if words & {"l", "left", "lt", "li"}:
        return "l"
    if words & {"r", "right", "rt", "re"}:
        return "r"
    return None


_BRACED_WORDS = re.compile(r"corrected|braced|after|with_brace|desired", re.IGNORECASE)  # a curve with the brace


def _find_columns(names: list[str], x_name: str, side: str | None, path: Path,
                  chosen: dict[str, str]) -> tuple[dict[str, str], list[str]]:
    """Compartment → column by name; notes on choices among several (the run's knee, the surer name)."""
    bases = {n: split_label(n, _FORCE_LABELS)[0] for n in names}
    candidates: dict[str, list[tuple[int, str]]] = {k: [] for k in COMPARTMENTS}
    for n in names:
        if n == x_name or n in chosen.values():
            continue
        found = _compartment_of(bases[n])
        if found and found[0] not in chosen:
            candidates[found[0]].append((found[1], n))
    out, notes = {}, []
    for key, cands in candidates.items():
        if not cands:
            continue
        pool = [n for _, n in cands]
        if len(pool) > 1 and side is not None:
            mine = [n for n in pool if _side_of(bases[n]) == side]
            if mine and len(mine) < len(pool):
                notes.append(f"{key}: {', '.join(mine)} for the run's {'left' if side == 'l' else 'right'} knee, not "
                             f"{', '.join(n for n in pool if n not in mine)}")
                pool = mine
        if len(pool) > 1:
            best = max(r for r, n in cands if n in pool)
            top = [n for r, n in cands if n in pool and r == best]
            if len(top) == 1:
                notes.append(f"{key}: {top[0]} rather than {', '.join(n for n in pool if n != top[0])}")
                pool = top
        if len(pool) > 1:
            plain = [n for n in pool if not _BRACED_WORDS.search(bases[n])]
            if len(plain) == 1:  # the unbraced curve beside its braced ones (unloader's own _knee_loads.sto)
                notes.append(f"{key}: {plain[0]}, the unbraced curve, rather than {', '.join(n for n in pool if n != plain[0])}")
                pool = plain
        if len(pool) > 1:
            raise UnloaderError(f"several {key} columns ({', '.join(pool)}): choose one with --columns {key}=NAME", file=path)
        out[key] = pool[0]
        if side is not None and _side_of(bases[pool[0]]) not in (None, side):
            notes.append(f"{key}: column {pool[0]!r} names the other knee than the run's ({side})")
    return out, notes


def _x_kind(name: str, label_kind: str | None, values: np.ndarray, declared: str | None, path: Path) -> str:
    """time (s), ms, percent (of the gait cycle) or fraction (0-1 of it), from --x, the label, the name, the span."""
    finite = values[np.isfinite(values)]
    spans_unit = len(finite) > 1 and finite.min() >= -1e-9 and finite.max() <= 1.0 + 1e-9
    if declared is not None:
        return declared
    words = set(_tokens(name))
    if words & {"stance"}:  # % (or a 0-1 fraction) of stance: heel strike to the same foot's toe-off
        return "stance_fraction" if spans_unit else "stance"
    if label_kind is not None:
        if label_kind in ("percent", "stance") and spans_unit:
            return "fraction" if label_kind == "percent" else "stance_fraction"
        return label_kind
    if words & {"frame", "frames", "sample", "samples", "index", "idx", "row"}:
        raise UnloaderError(f"column {name!r} counts frames, not time (s) or % gait cycle: give a time column, "
                            "or --x percent / --x fraction if it is the gait cycle", file=path)
    if words & {"fraction", "frac"}:
        return "fraction"
    normalised = words & {"percent", "pct", "%", "cycle", "gc", "stride", "phase", "normalised", "normalized", "norm", "gait"}
    if normalised or "%" in name:
        return "fraction" if spans_unit else "percent"
    return "time"


_X_WORDS = {"time", "t", "sec", "seconds", "zeit", "percent", "pct", "%", "cycle", "gc", "stride", "phase",
            "fraction", "frac", "stance"}
_FRAME_WORDS = {"frame", "frames", "sample", "samples", "index", "idx"}


def _x_column(names: list[str]) -> str:
    """The abscissa: the first column named like time or % cycle, else like frames, else the first."""
    def named(words):
        return [n for n in names if set(_tokens(split_label(n, _X_LABELS)[0])) & words and _compartment_of(n) is None]
    return next(iter(named(_X_WORDS) + named(_FRAME_WORDS)), names[0])


def _unit_from_peaks(peaks: dict[str, float], body_weight_n: float | None) -> tuple[str | None, list[str]]:
    """The one reading putting every peak in ``PLAUSIBLE_PEAK_BW``, and all plausible ones.

    Every reading of ``CHECKED_UNITS`` is tried; the unit is the only plausible one when that is
    one of ``GUESSED_UNITS`` (a lone kN reading is not assumed), BW when BW and kN both are (the
    caller's note names the kN reading and ``--unit kN``), else None. Newton-family readings need a
    body weight: the run's, else any of 30-200 kg.

    Example
    -------
    A total peaking at 3.2 for a 72.6 kg subject (712 N) is 3.2 BW or 3.2 kN = 4.5 BW: both
    plausible; for 50 kg (490 N) 3.2 kN = 6.5 BW is too high, and 3.2 is BW:

    >>> _unit_from_peaks({"total": 3.2}, 72.6 * STANDARD_GRAVITY)  # BW taken, kN said in the note
    ('BW', ['BW', 'kN'])
    >>> _unit_from_peaks({"total": 3.2}, 50.0 * STANDARD_GRAVITY)
    ('BW', ['BW'])
    """
    weights = (body_weight_n, body_weight_n) if body_weight_n else tuple(m * STANDARD_GRAVITY for m in _MASS_RANGE_KG)
    plausible = []
    for unit in CHECKED_UNITS:
        family, factor = FORCE_UNITS[unit]
        if family == "BW":
            ok = all(PLAUSIBLE_PEAK_BW[k][0] <= p * factor <= PLAUSIBLE_PEAK_BW[k][1] for k, p in peaks.items())
        else:  # some weight W in range with lo <= p·factor/W <= hi for every column
            w_lo = max([weights[0]] + [p * factor / PLAUSIBLE_PEAK_BW[k][1] for k, p in peaks.items()])
            w_hi = min([weights[1]] + [p * factor / PLAUSIBLE_PEAK_BW[k][0] for k, p in peaks.items()])
            ok = w_lo <= w_hi
        if ok:
            plausible.append(unit)
    if plausible == ["BW", "kN"]:  # BW, the unit implant data are normalised to, over kN; the note names kN
        return "BW", plausible
    return (plausible[0] if len(plausible) == 1 and plausible[0] in GUESSED_UNITS else None), plausible


def _reading(peaks: dict[str, float], unit: str, body_weight_n: float | None) -> str:
    family, factor = FORCE_UNITS[unit]
    if family == "BW":
        return ", ".join(f"{k} {p * factor:.2f}" for k, p in peaks.items()) + " BW"
    if body_weight_n:
        return ", ".join(f"{k} {p * factor / body_weight_n:.2f}" for k, p in peaks.items()) + " BW"
    return ", ".join(f"{k} {p * factor:.0f}" for k, p in peaks.items()) + " N"


def _column_units(table: Table, found: dict[str, str], curves: dict[str, np.ndarray], declared: str | None,
                  body_weight_n: float | None, path: Path) -> tuple[dict[str, str], str]:
    """Each compartment's unit: --unit, else its label (name, units row, storage header), else from the peaks."""
    labelled, how = {}, {}
    for key, name in found.items():
        _, label, unit = split_label(name, _FORCE_LABELS)
        where = "the column names"
        if label is None and table.units_row is not None:
            cell = table.units_row[table.names.index(name)]
            if cell:
                label = cell
                unit = _FORCE_LABELS.get(_label_key(cell.strip("()[]{} ")), "?")
                where = "the units row"
        if label is None and table.header_unit is not None:
            label, unit, where = table.header_unit, table.header_unit, "the file header"
        if unit == "?":
            raise UnloaderError(f"unit {label!r} is not one I read ({_ACCEPTED}): declare one with --unit",
                                file=path, column=name)
        if unit is not None:
            if declared is not None and unit != declared:
                raise UnloaderError(f"--unit {declared} but the column says {label!r} ({unit})", file=path, column=name)
            labelled[key], how[key] = unit, where
    if declared is not None:
        return {k: declared for k in found}, f"{declared} (declared)"
    if len(labelled) == len(found):
        units = sorted(set(labelled.values()))
        return labelled, f"{'/'.join(units)} (from {', '.join(sorted(set(how.values())))})"
    if labelled and len(set(labelled.values())) == 1:
        unit = next(iter(labelled.values()))
        return {k: unit for k in found}, f"{unit} (from {next(iter(how.values()))}; unlabelled columns taken alike)"
    if labelled:
        missing = [found[k] for k in found if k not in labelled]
        raise UnloaderError(f"columns {', '.join(missing)} have no unit while others differ: declare one with --unit", file=path)
    peaks = {k: float(np.nanmax(v)) for k, v in curves.items()}
    unit, plausible = _unit_from_peaks(peaks, body_weight_n)
    weight = f"{body_weight_n:.0f} N body weight" if body_weight_n else "a 30-200 kg body"
    if unit is None and len(plausible) > 1:
        readings = "; ".join(f"as {u}: {_reading(peaks, u, body_weight_n)}" for u in plausible)
        raise UnloaderError(f"no unit label and the peaks read plausibly in more than one unit for {weight} ({readings}): "
                            f"declare one with --unit ({'/'.join(plausible)}) or label the columns (e.g. medial_N)", file=path)
    if unit is None and plausible:  # kN alone: never assumed
        raise UnloaderError(f"no unit label and the peaks read plausibly only as {plausible[0]} for {weight} "
                            f"({_reading(peaks, plausible[0], body_weight_n)}), a unit never assumed: declare it with "
                            f"--unit {plausible[0]} or label the columns (e.g. medial_{plausible[0]})", file=path)
    if unit is None:
        readings = "; ".join(f"as {u}: {_reading(peaks, u, body_weight_n)}" for u in CHECKED_UNITS)
        raise UnloaderError(f"no unit label and no unit gives a walking knee's peaks (total 1-6 BW) for {weight} "
                            f"({readings}): declare one with --unit", file=path)
    if len(plausible) > 1:  # BW over kN
        return {k: unit for k in found}, (
            f"{unit} (assumed from the values for {weight}: {_reading(peaks, unit, body_weight_n)}; in kN they would read "
            f"{_reading(peaks, 'kN', body_weight_n)}, plausible too: give --unit kN if the file is in kN, or label the columns)")
    return {k: unit for k in found}, (f"{unit} (assumed from the values: the only one of {'/'.join(CHECKED_UNITS)} giving "
                                      f"plausible peaks for {weight}: {_reading(peaks, unit, body_weight_n)})")


SHARE_TOLERANCE = 1.0  # percentage points: shares rounded to whole % still sum to 100 within it
_SHARE_WORDS = {"share", "ratio", "fraction", "proportion"}


def _refuse_share_names(found: dict[str, str], chosen: dict[str, str], path: Path) -> None:
    """Refuse a compartment column found by name that is named as a share of the total (``medial_ratio``,
    ``Medial share (%)``, ``medial_fraction``): a share is no force, whatever its unit (``--columns``
    names a column deliberately and is not second-guessed).

    >>> _refuse_share_names({"medial": "medial_ratio", "total": "total_N"}, {}, Path("m.csv"))
    Traceback (most recent call last):
    ...
    pipeline.errors.UnloaderError: m.csv: the medial column 'medial_ratio' is named as a share of the total, not a force: give the compartment forces (N or BW), or name the column with --columns
    """
    for key, name in found.items():
        if key in chosen or key == "total":
            continue
        if _SHARE_WORDS & set(_tokens(name)):
            raise UnloaderError(f"the {key} column {name!r} is named as a share of the total, not a force: give the "
                                "compartment forces (N or BW), or name the column with --columns", file=path)


def _refuse_shares(curves: dict[str, np.ndarray], found: dict[str, str], path: Path) -> None:
    """Refuse a medial and a lateral column that sum to 100 on every loaded row: each compartment's
    share of the total in %, not a force (``Medial (%)``, ``Lateral (%)``; a bare % reads as %BW).

    Two forces in %BW never do: their sum is the total, 30-300 %BW over a cycle. Loaded rows are
    those with both numbers whose total column (when there is one) exceeds 20 % of its peak,
    else whose medial + lateral is not 0 (a share file may write 0 and 0 in swing); at least
    ``MIN_SAMPLES_IN_CYCLE`` of them, each within ``SHARE_TOLERANCE`` of 100.

    Example
    -------
    >>> medial = np.array([70.0, 65.0, 60.0, 55.0, 50.0] * 2 + [0.0])
    >>> _refuse_shares({"medial": medial, "lateral": np.r_[100.0 - medial[:-1], 0.0]},
    ...                {"medial": "Medial (%)", "lateral": "Lateral (%)"}, Path("m.csv"))
    Traceback (most recent call last):
    ...
    pipeline.errors.UnloaderError: m.csv: the medial 'Medial (%)' and lateral 'Lateral (%)' columns sum to 100 on every loaded row (10 rows): shares of the total, not forces; give the compartment forces (N or BW)
    """
    if not {"medial", "lateral"} <= set(curves):
        return
    medial, lateral = curves["medial"], curves["lateral"]
    loaded = np.isfinite(medial) & np.isfinite(lateral)
    total = curves.get("total")
    if total is not None and np.isfinite(total[loaded]).any():
        with np.errstate(invalid="ignore"):
            loaded &= total > 0.2 * np.nanmax(total[loaded])
    else:
        loaded &= (medial + lateral) != 0
    if loaded.sum() < MIN_SAMPLES_IN_CYCLE:
        return
    for whole, unit in ((100.0, "100"), (1.0, "1")):
        if np.all(np.abs(medial[loaded] + lateral[loaded] - whole) <= SHARE_TOLERANCE * whole / 100.0):
            raise UnloaderError(
                f"the medial {found['medial']!r} and lateral {found['lateral']!r} columns sum to {unit} on every loaded "
                f"row ({int(loaded.sum())} rows): shares of the total, not forces; give the compartment forces (N or BW)",
                file=path)


@dataclass
class MeasuredForces:
    """Compartment forces read from a file: x (s or % cycle) and curves (N or BW), with what was detected.

    ``unit`` is "N" or "BW" (or "mixed": see ``column_units``); NaN marks a missing sample.
    """

    x: np.ndarray
    x_kind: str
    curves: dict[str, np.ndarray]
    unit: str  # "N", "BW" or "mixed"
    columns: dict[str, str]
    path: Path | None = None
    notes: list[str] = field(default_factory=list)
    column_units: dict[str, str] = field(default_factory=dict)


def read_measured(path, columns: dict[str, str] | None = None, unit: str | None = None, x_kind: str | None = None,
                  body_weight_n: float | None = None, side: str | None = None) -> MeasuredForces:
    """Measured medial/lateral/total forces from a ``.sto``/``.mot`` or ``.csv`` (``.txt``, ``.tsv``).

    Columns: given (``columns``: compartment → name, ``x`` → the abscissa) or found by name
    (medial: a word ``med...``/``MCF``; lateral: ``lat...``/``LCF``; total: ``total``/``TCF``/``sum``,
    else ``axial``/``Fz``/``KCF``, else ``F``/``F_res``; SD/min/max/moment columns never; with
    several, the one naming the run's ``side`` (``medial_l``, ``left_medial``)); x: the first column
    named like time or % cycle, else like frames, else the first column.

    x: ``x_kind`` ("time", "percent", "fraction", "stance"), else the label (``(s)``, ``(ms)``,
    ``[%]``), else the name (percent/pct/%/cycle/gc/stride: % gait cycle, or a fraction of it when
    its values span 0-1; stance: % of stance, or a fraction; frame/sample/index refused), else
    time in s. Fractions become percent, ms s.

    Unit per column: ``unit`` (any of ``FORCE_UNITS``), else a label (``_N``, ``(kN)``, ``[%BW]``,
    ``(lbf)``, ``[kg]`` = kgf; a units row under the names; a storage header's ``units=``), else
    the one of BW/%BW/N/lbf that gives a walking knee's peaks (``PLAUSIBLE_PEAK_BW``) for
    ``body_weight_n`` (N; unknown: any 30-200 kg), else refused. Curves come out in N or BW.
    A column whose values are mostly negative (compression negative) is flipped, with a note.
    """
    path = Path(path)
    if path.suffix.lower() not in (".sto", ".mot", ".csv", ".txt", ".tsv"):
        raise UnloaderError("measured forces must be a .sto, .mot or .csv file", file=path)
    if unit is not None and unit not in FORCE_UNITS:
        raise UnloaderError(f"unit must be one of {', '.join(FORCE_UNITS)}, not {unit!r}")
    if x_kind is not None and x_kind not in ("time", "percent", "fraction", "stance"):
        raise UnloaderError(f"x must be 'time', 'percent', 'fraction' or 'stance', not {x_kind!r}")
    table = read_table(path)
    names = table.names
    chosen = dict(columns or {})
    if table.by_position and not chosen:
        raise UnloaderError("the first line is numbers, not a column line: add one naming the columns "
                            "(e.g. time,medial,lateral,total) or name them by position (--columns x=1,medial=2,lateral=3)",
                            file=path, line=table.lines[0])
    for key, name in chosen.items():
        if name not in names:
            raise UnloaderError(f"no column {name!r} for {key} (columns: {', '.join(names)})", file=path)
    x_name = chosen.pop("x", None) or _x_column(names)
    found, notes = _find_columns(names, x_name, side, path, chosen)
    found = {k: chosen.get(k, found.get(k)) for k in COMPARTMENTS if chosen.get(k, found.get(k))}
    if not found:
        raise UnloaderError(
            f"no medial, lateral or total column among {', '.join(names)}: name them with "
            "--columns medial=NAME,lateral=NAME,total=NAME", file=path)
    unused = [n for n in names if n and n != x_name and n not in found.values()]
    x_label, x_label_kind = split_label(x_name, _X_LABELS)[1:]
    if x_label is None and table.units_row is not None and table.units_row[names.index(x_name)]:
        x_label = table.units_row[names.index(x_name)]
        x_label_kind = _X_LABELS.get(_label_key(x_label.strip("()[]{} ")), "?")
    if x_label_kind == "?":
        raise UnloaderError(f"unit {x_label!r} of the abscissa is not one I read (s, ms, %, fraction)", file=path, column=x_name)
    x = table.data[:, names.index(x_name)]
    kind = _x_kind(x_name, x_label_kind, x, x_kind, path)
    rows = np.isfinite(x)
    if rows.sum() < len(x):
        notes.append(f"{int((~rows).sum())} rows without {x_name!r} left out")
    x = x[rows]
    if len(x) < 2:
        raise UnloaderError(f"column {x_name!r} has fewer than 2 numbers", file=path)
    steps = np.diff(x)
    if np.any(steps <= 0):
        line = table.lines[int(np.flatnonzero(rows)[int(np.argmax(steps <= 0)) + 1])]
        raise UnloaderError(f"column {x_name!r} must increase strictly", file=path, line=line)
    if kind == "ms":
        x, kind = x / 1000.0, "time"
        notes.append(f"{x_name!r} in ms, read as s")
    elif kind == "s":
        kind = "time"
    elif kind == "fraction":
        if x.max() > 1.0 + 1e-9 or x.min() < -1e-9:
            raise UnloaderError(f"column {x_name!r} is a fraction of the gait cycle but spans {x.min():g}-{x.max():g}, "
                                "not 0-1: give --x percent", file=path)
        x, kind = 100.0 * x, "percent"
        notes.append(f"{x_name!r} read as a 0-1 fraction of the gait cycle (×100 → %)")
    elif kind == "stance_fraction":
        x, kind = 100.0 * x, "stance"
        notes.append(f"{x_name!r} read as a 0-1 fraction of stance (×100 → %)")
    curves = {}
    for key, name in list(found.items()):
        values = table.data[rows, names.index(name)]
        finite = values[np.isfinite(values)]
        if len(finite) == 0:
            if len(found) == 1:
                raise UnloaderError("the column has no numbers", file=path, column=name)
            notes.append(f"{key} column {name!r} has no numbers: left out")
            del found[key]
            continue
        if finite.max() < 0.2 * -finite.min():
            values = -values
            notes.append(f"{name!r} is negative in compression: sign flipped")
        curves[key] = values
    if unit is None:
        _refuse_shares(curves, found, path)
    _refuse_share_names(found, chosen, path)
    units, how = _column_units(table, found, curves, unit, body_weight_n, path)
    column_units = {}
    for key in found:
        family, factor = FORCE_UNITS[units[key]]
        curves[key] = curves[key] * factor
        column_units[key] = family
    families = set(column_units.values())
    detected = families.pop() if len(families) == 1 else "mixed"
    used = ", ".join(f"{k} = {found[k]!r}" for k in COMPARTMENTS if k in found)
    x_says = {"time": "time, s", "percent": "% gait cycle", "stance": "% stance"}[kind]
    notes = [f"columns: {used}; x = {x_name!r} ({x_says})", f"unit: {how}"] + table.notes + notes
    if unused:
        notes.append(f"columns not used: {', '.join(unused)}")
    found = {**found, "x": x_name, "unit": how}
    return MeasuredForces(x, kind, curves, detected, found, path, notes, column_units)


@dataclass
class RunForces:
    """A run's compartment forces (N) on its time (s), the subject's mass, gait cycle, knee and first frame."""

    time: np.ndarray
    curves: dict[str, np.ndarray]
    mass_kg: float
    cycle_start: float | None
    cycle_end: float | None
    side: str | None = None
    trial_start: float | None = None  # the kinematics' first frame (s): the trial's clock
    stance_end: float | None = None  # the toe-off ending the cycle's stance (s)

    @property
    def has_cycle(self) -> bool:
        """Whether the run has a gait cycle (start before end)."""
        return self.cycle_start is not None and self.cycle_end is not None and self.cycle_end > self.cycle_start


def read_run(path) -> RunForces:
    """MCF, LCF and their sum (N), mass, gait cycle, knee side and first frame of a results file of ``unloader run``.

    The total is MCF + LCF, what an instrumented tibial tray measures: at condylar lift-off it
    exceeds F_axial by the collateral tissue's tension, which the loaded condyle carries too.
    """
    import h5py

    path = Path(path)
    _check_results_path(path)
    try:
        with h5py.File(path, "r") as h5:
            contact, ingest = h5["contact"], h5["ingest"]
            events = ingest["events"].attrs if "events" in ingest else {}
            side = events.get("side")
            start = float(events["cycle_start"]) if "cycle_start" in events else None
            toe_offs = ingest["events"]["toe_offs"][:] if "events" in ingest and "toe_offs" in ingest["events"] else []
            stance_end = next((float(t) for t in sorted(toe_offs) if start is not None and t > start), None)
            return RunForces(
                time=contact["time"][:],
                curves={"medial": contact["MCF"][:], "lateral": contact["LCF"][:], "total": contact["MCF"][:] + contact["LCF"][:]},
                mass_kg=float(ingest.attrs["subject_mass"]),
                cycle_start=float(events["cycle_start"]) if "cycle_start" in events else None,
                cycle_end=float(events["cycle_end"]) if "cycle_end" in events else None,
                side=side.decode() if isinstance(side, bytes) else (str(side) if side is not None else None),
                trial_start=float(ingest["time"][0]) if "time" in ingest else None,
                stance_end=stance_end,
            )
    except (OSError, KeyError) as error:
        raise UnloaderError(f"not a complete results file of `unloader run` ({error})", file=path) from None


def _is_results_file(path: Path) -> bool:
    """Whether ``path`` is an HDF5 file with the ``contact`` and ``ingest`` groups ``unloader run`` writes."""
    import h5py

    try:
        if not h5py.is_hdf5(path):
            return False
        with h5py.File(path, "r") as h5:
            return "contact" in h5 and "ingest" in h5
    except OSError:
        return False


def _results_files(folder: Path, recursive: bool, at_most: int = 2) -> list[Path]:
    """Up to ``at_most`` results files of ``unloader run`` in ``folder`` (and its subfolders when ``recursive``)."""
    found = []
    for candidate in sorted(folder.rglob("*.h5") if recursive else folder.glob("*.h5")):
        if candidate.is_file() and _is_results_file(candidate):
            found.append(candidate)
            if len(found) == at_most:
                break
    return found


def _check_results_path(path: Path) -> None:
    """One-line refusals of a results path that is a folder (naming the one results .h5 in it, if
    there is exactly one: a run's -o folder), missing, not a regular file or not HDF5 (naming the
    results .h5 beside it when there is one: a run's ``_knee_loads.sto`` given instead)."""
    import h5py

    from pipeline.errors import check_input_file

    if path.is_dir():
        inside = _results_files(path, recursive=True)
        which = f": {inside[0]}" if len(inside) == 1 else (" (it holds several)" if inside else " (it holds none)")
        raise UnloaderError(f"is a folder: give the results file (.h5) inside it{which}", file=path)
    check_input_file(path, "a results file of `unloader run` (.h5)")
    if not h5py.is_hdf5(path):
        beside = _results_files(path.parent, recursive=False)
        hint = f" (the one beside it is {beside[0]})" if len(beside) == 1 else ""
        raise UnloaderError(f"not an HDF5 results file of `unloader run`{hint}", file=path)


# a measured peak above this (BW), or all of them below the floor, mean a wrong unit, not a knee
_SANE_PEAK_BW = (0.1, 20.0)
MIN_CYCLE_COVER = 0.5  # share of the run's gait cycle the measured curve must span
MIN_SAMPLES_IN_CYCLE = 10  # ... with at least this many samples


def _overlap(a0: float, a1: float, b0: float, b1: float) -> float:
    return max(0.0, min(a1, b1) - max(a0, b0))


def check_time_base(run_x, measured_x, x_kind: str, reference: tuple[float, float], path=None) -> None:
    """Refuse a measured curve that is not on the run's x: it must span ``MIN_CYCLE_COVER`` of the
    gait cycle ``reference`` (0-100 %, or the cycle's s) inside the run with ``MIN_SAMPLES_IN_CYCLE`` samples.

    A full cycle in the wrong unit (0-1 or 0-100 taken as s, ms as s) fails both; a long recording
    on the run's clock that contains the run passes.
    """
    sx = np.asarray(measured_x, dtype=float)
    lo, hi = float(np.min(sx)), float(np.max(sx))
    r0, r1 = float(np.min(run_x)), float(np.max(run_x))
    c0, c1 = max(reference[0], r0), min(reference[1], r1)
    cover = _overlap(lo, hi, c0, c1) / (reference[1] - reference[0])
    samples = int(np.count_nonzero((sx >= c0) & (sx <= c1)))
    if cover >= MIN_CYCLE_COVER and samples >= MIN_SAMPLES_IN_CYCLE:
        return
    unit = X_UNITS[x_kind]
    raise UnloaderError(
        f"the measured x ({lo:g}-{hi:g} {unit}) covers {100 * cover:.0f} % of the run's gait cycle "
        f"({reference[0]:.4g}-{reference[1]:.4g} {unit}, run {r0:.4g}-{r1:.4g}) with {samples} samples "
        f"(at least {100 * MIN_CYCLE_COVER:.0f} % and {MIN_SAMPLES_IN_CYCLE} needed): check the time base "
        f"(--x percent or --x fraction for the gait cycle, 'time (ms)' for ms, --time-offset S for another clock)",
        file=path)


def best_lag(x, model, measured, max_lag: float) -> tuple[float, float, float]:
    """The shift of the measured curve (x units, |shift| ≤ ``max_lag``) that best correlates it with
    the model: (shift, r at that shift, r as given). A diagnostic of the time base, not a fit."""
    x, a, b = (np.asarray(v, dtype=float) for v in (x, model, measured))
    ok = np.isfinite(b)
    x, a, b = x[ok], a[ok], b[ok]
    step = float(np.median(np.diff(x))) if len(x) > 1 else 0.0

    def r_at(shift):
        inside = (x + shift >= x[0]) & (x + shift <= x[-1])
        if inside.sum() < max(3, len(x) // 2):
            return -np.inf
        moved = np.interp(x[inside] + shift, x, a)  # model at x + shift vs measured at x
        return pearson(moved, b[inside], default=-np.inf)

    n = int(max_lag // step) if step > 0 else 0
    shifts = step * np.arange(-n, n + 1)
    rs = np.array([r_at(s) for s in shifts])
    i = int(np.argmax(rs))
    return float(shifts[i]), float(rs[i]), r_at(0.0)


#: what ``compare_run(over=...)`` / ``unloader compare --over`` scores
OVER = {"cycle": "gait cycle", "stance": "stance", "window": "window"}


def run_stance(run: RunForces) -> tuple[float | None, str | None]:
    """Toe off (s) ending the stance of the run's gait cycle, and a note when it is estimated.

    Stance is the braced foot's heel strike (``cycle_start``) to its next toe off, when that toe
    off falls inside the cycle; otherwise it is placed at ``TOE_OFF_PHASE`` (62 %) of the cycle
    (Whittle 2007, Fig. 2.2), with a note. None without a gait cycle.
    """
    if not run.has_cycle:
        return None, None
    from pipeline.gait_events import TOE_OFF_PHASE, stance_end

    toe_off, estimated = stance_end(run.cycle_start, run.cycle_end, [] if run.stance_end is None else [run.stance_end])
    if not estimated:
        return toe_off, None
    return toe_off, (f"no toe off of the braced foot inside the gait cycle: its stance taken as the first "
                     f"{100 * TOE_OFF_PHASE:.0f} % of it (Whittle 2007), {run.cycle_start:.4g}-{toe_off:.4g} s")


def _r_inside(x, model, sx, measured, lo: float, hi: float) -> float:
    """Pearson r of the model (on ``x``) interpolated onto the measured samples ``sx`` within lo-hi."""
    keep = (sx >= max(lo, x[0])) & (sx <= min(hi, x[-1])) & np.isfinite(measured)
    if keep.sum() < MIN_SAMPLES_IN_CYCLE:
        return float("nan")
    return pearson(np.interp(sx[keep], x, model), measured[keep])


def pearson(a: np.ndarray, b: np.ndarray, default: float = float("nan")) -> float:
    """Pearson r of two equally long curves; ``default`` when either is constant (r undefined)."""
    return float(np.corrcoef(a, b)[0, 1]) if np.std(a) > 0 and np.std(b) > 0 else default


CLEAR_READING_R = 0.9  # a reading of a measured 0 is taken alone when it follows the run this well ...
CLEAR_READING_MARGIN = 0.2  # ... and every other reading by this much less


def _one_clear_reading(r: dict, sx: np.ndarray, lo: float, hi: float, dt: float) -> float | None:
    """The offset of the only reading under which the measured time covers at least half of lo-hi
    (s; a stance-only export does) with Pearson r of at least :data:`CLEAR_READING_R`, every other
    reading below it by :data:`CLEAR_READING_MARGIN`;
    None when there is no such single reading (the user then says which with --time-offset)."""
    fits = {o: v for o, v in r.items() if np.isfinite(v)}
    best = max(fits, key=fits.get, default=None)
    if best is None or fits[best] < CLEAR_READING_R:
        return None
    if any(v > fits[best] - CLEAR_READING_MARGIN for o, v in fits.items() if o != best):
        return None
    covered = min(sx[-1] + best, hi) - max(sx[0] + best, lo)
    return best if covered >= 0.5 * (hi - lo) - 2 * dt else None  # half the cycle, as every measured file must


def _clock_from_zero(run: RunForces, model: dict, sx: np.ndarray, meas: dict, path) -> tuple[float, str]:
    """The offset (s) of a measured time starting at 0 (or within its first few sample periods) while the trial
    starts later, and a note; or refused.

    Readings of its 0: the trial's clock (offset 0), the trial's first frame (offset = trial
    start), the cycle's heel strike (offset = cycle start); or the x is % cycle. The trial's
    clock is taken when on it the file spans the run's gait cycle (within the run's window)
    and no other reading correlates better with the run by more than 0.2 (what a synchronised
    telemetry export is); else the one reading that covers at least half the cycle and follows the run
    (r ≥ 0.9, every other reading 0.2 lower: :func:`_one_clear_reading`), with a note; otherwise
    the file is refused, naming every reading.
    """
    x = np.asarray(run.time, dtype=float)
    start = run.trial_start if run.trial_start is not None else float(x[0])
    known = run.has_cycle
    c0, c1 = (run.cycle_start, run.cycle_end) if known else (float(x[0]), float(x[-1]))
    lo, hi = max(c0, float(x[0])), min(c1, float(x[-1]))
    dt = float(np.median(np.diff(sx)))
    key = next(k for k in ("total", "medial", "lateral") if k in meas)
    readings = {0.0: "on the trial's clock", start: "0 = the trial's first frame", c0: "0 = the cycle's heel strike"}
    r = {offset: _r_inside(x, model[key], sx + offset, meas[key], lo, hi) for offset in readings}
    span = f"{sx[0]:g}-{sx[-1]:g} s"
    cycle = f"the run's gait cycle {c0:.4g}-{c1:.4g} s" if known else f"the run's window {c0:.4g}-{c1:.4g} s"
    spans = sx[-1] >= hi - 2 * dt
    others = {o: v for o, v in r.items() if o != 0.0 and np.isfinite(v)}
    better = {o: v for o, v in others.items() if not np.isfinite(r[0.0]) or v > r[0.0] + 0.2}
    if spans and not better:
        alternatives = "; ".join(f"{readings[o]} r {v:.2f} (--time-offset {o:.4g})" for o, v in others.items())
        return 0.0, (f"the measured time ({span}) starts at {sx[0]:g} s, the trial at {start:.4g} s: read on the trial's clock, "
                     f"over which it spans {cycle} ({key} r {r[0.0]:.2f}"
                     + (f"; {alternatives})" if alternatives else ")"))

    clear = _one_clear_reading(r, sx, lo, hi, dt)
    if clear is not None:
        rest = "; ".join(f"{readings[o]} r {v:.2f}" for o, v in r.items() if o != clear and np.isfinite(v))
        return clear, (f"the measured time ({span}) starts at {sx[0]:g} s, the trial at {start:.4g} s: read with "
                       f"{readings[clear]} (--time-offset {clear:.4g}), the one reading that covers {cycle} (at least half of it) and follows "
                       f"the run ({key} r {r[clear]:.2f}; {rest})")

    def option(offset):
        fit = f", {key} r {r[offset]:.2f}" if np.isfinite(r[offset]) else ""
        return f"--time-offset {offset:.4g} if {readings[offset].replace('0 = ', 'its 0 is ')}{fit}"

    why = (f"on the trial's clock it does not span {cycle}" if not spans else
           f"another reading fits much better than the trial's clock")
    length = f" (the file lasts {sx[-1] - sx[0]:.4g} s, the cycle {c1 - c0:.4g} s)" if known else ""
    raise UnloaderError(
        f"the measured time ({span}) starts at {sx[0]:g} s, the trial at {start:.4g} s, and {why}: say which 0 it has: "
        f"{option(start)}, {option(c0)}{length}, {option(0.0).replace('if on', 'if it is on')}, "
        "or --x percent if it is % of the gait cycle", file=path)


def compare_run(run: RunForces, measured: MeasuredForces, loaded_fraction: float = 0.2,
                time_offset: float | None = None, over: str = "cycle") -> Comparison:
    """The run against the measured curves, both in BW, on the measured x (s or % cycle).

    ``over`` is what is scored: ``"cycle"`` (the run's gait cycle, heel strike to heel strike:
    the measured samples outside it are left out, with a note), ``"stance"`` (its heel strike to
    toe off) or ``"window"`` (every measured sample inside the run's analysed window). The peaks
    are always the highest local maxima in the first and in the second half of the cycle's stance
    (:func:`run_stance`, :func:`peak_pair`), for the run and the measured curve alike.

    ``time_offset`` (s) is added to a measured time. Without it, a measured time starting at 0
    while the trial's first frame is later is read on the trial's clock when it spans the run's
    cycle there, and refused otherwise (:func:`_clock_from_zero`).
    """
    if over not in OVER:
        raise UnloaderError(f"over must be one of {', '.join(OVER)}, not {over!r}")
    weight = run.mass_kg * STANDARD_GRAVITY
    model = {k: v / weight for k, v in run.curves.items()}
    units = measured.column_units or {k: measured.unit for k in measured.curves}
    meas = {k: v if units[k] == "BW" else v / weight for k, v in measured.curves.items()}
    peaks = {k: float(np.nanmax(v)) for k, v in meas.items()}
    for k, peak in peaks.items():
        if peak > _SANE_PEAK_BW[1] or max(peaks.values()) < _SANE_PEAK_BW[0]:
            raise UnloaderError(
                f"the measured {k} force peaks at {peak:.3g} BW for the run's {run.mass_kg:g} kg "
                f"(read as {measured.columns.get('unit', measured.unit)}): not a knee's load; check the unit (--unit)",
                file=measured.path, column=measured.columns.get(k))
    x = run.time
    sx = np.asarray(measured.x, dtype=float)
    notes = list(measured.notes)
    toe_off, stance_note = run_stance(run)
    known = run.has_cycle
    if measured.x_kind in ("percent", "stance"):
        end = run.cycle_end if measured.x_kind == "percent" else run.stance_end
        if run.cycle_start is None or end is None:
            what = "gait cycle" if measured.x_kind == "percent" else "toe-off after the cycle's heel strike"
            raise UnloaderError(f"the measured curve is over {X_UNITS[measured.x_kind]} but the results file has no {what}")
        x = percent_of_cycle(run.time, run.cycle_start, end)
        reference = (0.0, 100.0)
        if time_offset is not None:
            raise UnloaderError("--time-offset applies to a measured time (s), not to % gait cycle or stance")
        if measured.x_kind == "percent":
            stance = (0.0, float(percent_of_cycle(toe_off, run.cycle_start, run.cycle_end)))
        else:
            stance, stance_note = (0.0, 100.0), None
    else:
        if time_offset is not None:
            sx = sx + time_offset
            notes.append(f"measured time shifted by {time_offset:+g} s")
        else:
            start = run.trial_start if run.trial_start is not None else float(run.time[0])
            step = float(np.median(np.diff(sx)))
            # a file from 0, or from its first few sample periods as DAQ exports write it (0.01 s at 100 Hz)
            if -1e-9 < sx[0] <= 3.5 * step and start > max(1e-6, 4 * step):
                offset, note = _clock_from_zero(run, model, sx, meas, measured.path)
                sx = sx + offset
                notes.append(note)
        reference = (run.cycle_start, run.cycle_end) if known else (float(x.min()), float(x.max()))
        stance = (run.cycle_start, toe_off) if toe_off is not None else None
    scored = {"cycle": reference if known or measured.x_kind != "time" else None, "stance": stance, "window": None}[over]
    if over != "window" and scored is None:
        notes.append(f"the results file has no gait cycle: scored over the run's window, not its {OVER[over]}")
    if stance is None:
        notes.append("the results file has no gait cycle: peaks are the halves of the measured curve's loaded span")
    elif stance_note:
        notes.append(stance_note)
    check_time_base(x, sx, measured.x_kind, reference, measured.path)
    name = OVER[over] if scored is not None else OVER["window"]
    out = compare_forces(x, model, sx, meas, loaded_fraction, measured.x_kind, scored=scored, over=name, stance=stance)
    unit = X_UNITS[measured.x_kind]
    scored_text = f"the run's {name}" + (f" ({scored[0]:.4g}-{scored[1]:.4g} {unit})" if scored is not None else "")
    peaks_text = (f"; peaks: the highest in the first and in the second half of stance ({stance[0]:.4g}-{stance[1]:.4g} {unit})"
                  if stance is not None else "")
    notes.append(f"scored over {scored_text}{peaks_text}")
    key = next(k for k in ("total", "medial", "lateral") if k in out.metrics)
    shift, r_best, r_given = best_lag(out.x, out.model[key], out.measured[key], 0.25 * (reference[1] - reference[0]))
    if abs(shift) > 0.05 * (reference[1] - reference[0]) and r_best - r_given > 0.2:
        notes.append(f"time base? the {key} curves agree best with the measured x moved by {shift:+.3g} {unit} "
                     f"(r {r_best:.2f} against {r_given:.2f} as given)")
    exchanged = _exchanged_note(out)
    if exchanged:
        notes.append(exchanged)
    out.notes[:0] = notes
    return out


def _exchanged_note(c: Comparison) -> str:
    """A note when the measured medial and lateral curves fit the run much better exchanged (each:
    r higher and RMSE under 60 % of the labelled one's): a file in the other knee's naming."""
    if not {"medial", "lateral"} <= set(c.metrics):
        return ""
    ok = np.isfinite(c.measured["medial"]) & np.isfinite(c.measured["lateral"])
    if ok.sum() < 3:
        return ""
    given = [c.metrics[k] for k in ("medial", "lateral")]
    swapped = [(pearson(c.model[a][ok], c.measured[b][ok]), float(np.sqrt(np.mean((c.model[a][ok] - c.measured[b][ok]) ** 2))))
               for a, b in (("medial", "lateral"), ("lateral", "medial"))]
    if all(r > g.r and rmse < 0.6 * g.rmse_bw for (r, rmse), g in zip(swapped, given)):
        return (f"medial and lateral? the run's medial curve agrees with the measured lateral (r {swapped[0][0]:.2f}, "
                f"RMSE {swapped[0][1]:.3f} BW) and its lateral with the measured medial (r {swapped[1][0]:.2f}) better "
                f"than as labelled (r {given[0].r:.2f} / {given[1].r:.2f}): a file in the other knee's naming?")
    return ""


def format_comparison(c: Comparison) -> str:
    """A plain-text table of the metrics."""
    dx = X_UNITS[c.x_kind]
    lines = [f"{'':8s} {'RMSE [BW]':>10s} {'r':>7s} {'1st peak err [BW]':>18s} {'2nd peak err [BW]':>18s} "
             f"{'1st dt [' + dx + ']':>14s} {'2nd dt [' + dx + ']':>14s} {'measured peaks [BW]':>20s}"]
    def shown(value: float, digits: int) -> float:
        return round(value, digits) + 0.0  # -0.0004 prints 0.000, not -0.000

    for k, m in c.metrics.items():
        lines.append(f"{k:8s} {shown(m.rmse_bw, 3):10.3f} {m.r:7.3f} {shown(m.first_peak_error_bw, 3):18.3f} "
                     f"{shown(m.second_peak_error_bw, 3):18.3f} {shown(m.first_peak_dt, 4):14.3g} "
                     f"{shown(m.second_peak_dt, 4):14.3g} {m.measured_peaks_bw[0]:9.2f} {m.measured_peaks_bw[1]:9.2f}")
    return "\n".join(lines + [f"note: {n}" for n in c.notes])


def plot_comparison(c: Comparison, path) -> Path:
    """One panel per compartment, model and measured (BW) over the scored samples, the run's stance
    shaded and split at its middle (the halves the peaks are taken in), written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.files import publish, temporary_beside

    path = Path(path)
    fig, axes = plt.subplots(1, len(c.metrics), figsize=(4.2 * len(c.metrics), 3.4), squeeze=False)
    for ax, (k, m) in zip(axes[0], c.metrics.items()):
        ax.plot(c.x, c.measured[k], "k-", label="measured")
        ax.plot(c.x, c.model[k], "C0--", label="unloader")
        if c.stance is not None:  # the stance halves the peaks are taken in
            ax.axvspan(*c.stance, color="0.92", zorder=0, label="stance")
            ax.axvline(0.5 * (c.stance[0] + c.stance[1]), color="0.7", lw=0.8, zorder=0)
        ax.set_title(f"{k}: RMSE {m.rmse_bw:.2f} BW, r {m.r:.2f}")
        ax.set_xlabel({"time": "time [s]", "percent": "gait cycle [%]", "stance": "stance [%]"}[c.x_kind])
        ax.set_ylabel("force [BW]")
        ax.legend(frameon=False)
    fig.tight_layout()
    tmp = temporary_beside(path)
    fig.savefig(tmp, format="png", dpi=120)
    plt.close(fig)
    publish(tmp, path)
    return path
