"""OpenSim functions of one coordinate, with exact first and second derivatives.

A CustomJoint's TransformAxis moves the child by ``f(theta)`` along or about its axis. This
module evaluates the functions OpenSim uses for that, **as OpenSim evaluates them**:

- ``Constant``: f = c.
- ``LinearFunction``: coefficients (a, b), f = a·x + b.
- ``SimmSpline``: SIMM's cubic spline (opensim-core ``Common/SimmSpline.cpp``). It is *not*
  scipy's ``CubicSpline``: its end conditions match the third derivative at each end to
  that of the cubic through the first (last) four knots (Forsythe, Malcolm & Moler 1977,
  routine ``spline``); outside the knots it extrapolates linearly with the end slope
  (f'' = 0 there). With fewer than four knots the end third derivatives are zero; with two
  knots it is the straight line.
  ``NaturalCubicSpline`` (and the older ``natCubicSpline``) *is* this spline in OpenSim 4.x: its
  type registry renames both to SimmSpline on reading (opensim-core
  ``RegisterTypes_osimCommon.cpp``: "temporarily map old NaturalCubicSpline (which wasn't a
  natural cubic spline) to renamed SimmSpline class"); OpenSim 4.6 loads such a model with
  SimmSpline functions (checked in tests/model/test_osim_joints.py).
- ``GCVSpline``: OpenSim 4.6's interpolating spline of odd degree 2m − 1 (``half_order`` m = 1..4)
  through the knots, with natural end conditions (derivatives m … 2m − 2 zero at both ends:
  for a cubic, scipy's ``CubicSpline(bc_type='natural')``); outside the knots, the Taylor
  polynomial of degree m − 1 at the end knot (constant for m = 1, the end tangent for a cubic).
  Only ``error_variance`` 0 (the interpolant) is read; a smoothing GCVSpline is refused.
- ``MultiplierFunction``: f = scale · g(x) (the scaling OpenSim's ScaleTool writes).
- ``PiecewiseLinearFunction`` and ``PolynomialFunction``, for completeness.

Every function maps to and from a JSON dictionary (the model sidecar), so the sidecar holds
the OpenSim definition (knots, coefficients, scale), not a resampled table.

Example
-------
>>> f = SimmSpline([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 4.0, 9.0])
>>> round(float(f.value(1.5)), 12), round(float(f.derivative(1.5, 1)), 12)
(2.25, 3.0)
>>> MultiplierFunction(f, 2.0).to_dict()["scale"]
2.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pipeline.errors import UnloaderError


class Function(Protocol):
    """f(x) with ``value(x)`` and ``derivative(x, order)`` for order 1 and 2, vectorised."""

    def value(self, x): ...

    def derivative(self, x, order: int): ...

    def to_dict(self) -> dict: ...


def evaluate(f, x):
    """(f(x), f′(x), f″(x)) in one call: one segment search for splines (``f.evaluate``),
    three calls for the other functions."""
    own = getattr(f, "evaluate", None)
    if own is not None:
        return own(x)
    return f.value(x), f.derivative(x, 1), f.derivative(x, 2)


def _check_order(order: int) -> None:
    if order not in (1, 2):
        raise ValueError(f"derivative order must be 1 or 2, not {order}")


@dataclass(frozen=True)
class Constant:
    """f(x) = value (SI: m for a translation, rad for a rotation)."""

    constant: float

    def value(self, x):
        return np.full(np.shape(x), float(self.constant))

    def derivative(self, x, order: int):
        _check_order(order)
        return np.zeros(np.shape(x))

    def to_dict(self) -> dict:
        return {"type": "Constant", "value": float(self.constant)}


@dataclass(frozen=True)
class LinearFunction:
    """f(x) = slope·x + intercept (OpenSim ``<coefficients>slope intercept</coefficients>``)."""

    slope: float
    intercept: float = 0.0

    def value(self, x):
        return self.slope * np.asarray(x, dtype=float) + self.intercept

    def derivative(self, x, order: int):
        _check_order(order)
        return np.full(np.shape(x), float(self.slope) if order == 1 else 0.0)

    def to_dict(self) -> dict:
        return {"type": "LinearFunction", "coefficients": [float(self.slope), float(self.intercept)]}


@dataclass(frozen=True)
class MultiplierFunction:
    """f(x) = scale · g(x)."""

    function: object
    scale: float

    def value(self, x):
        return self.scale * self.function.value(x)

    def derivative(self, x, order: int):
        return self.scale * self.function.derivative(x, order)

    def evaluate(self, x):
        return tuple(self.scale * part for part in evaluate(self.function, x))

    def to_dict(self) -> dict:
        return {"type": "MultiplierFunction", "scale": float(self.scale), "function": self.function.to_dict()}


@dataclass(frozen=True)
class PolynomialFunction:
    """f(x) = Σ c_i x^(n−i), coefficients highest power first (OpenSim's convention)."""

    coefficients: tuple

    def value(self, x):
        return np.polyval(np.asarray(self.coefficients, float), np.asarray(x, float))

    def derivative(self, x, order: int):
        _check_order(order)
        return np.polyval(np.polyder(np.asarray(self.coefficients, float), order), np.asarray(x, float))

    def to_dict(self) -> dict:
        return {"type": "PolynomialFunction", "coefficients": [float(c) for c in self.coefficients]}


class PiecewiseLinearFunction:
    """Straight lines between knots, extrapolated with the end segments' slopes."""

    def __init__(self, x, y):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        _check_knots(self.x, self.y)

    def _segment(self, x):
        return np.minimum(np.maximum(np.searchsorted(self.x, x, side="right") - 1, 0), len(self.x) - 2)  # np.clip's value, without its checks

    def value(self, x):
        x = np.asarray(x, dtype=float)
        k = self._segment(x)
        slope = (self.y[k + 1] - self.y[k]) / (self.x[k + 1] - self.x[k])
        return self.y[k] + slope * (x - self.x[k])

    def derivative(self, x, order: int):
        _check_order(order)
        x = np.asarray(x, dtype=float)
        if order == 2:
            return np.zeros(x.shape)
        k = self._segment(x)
        return (self.y[k + 1] - self.y[k]) / (self.x[k + 1] - self.x[k])

    def to_dict(self) -> dict:
        return {"type": "PiecewiseLinearFunction", "x": self.x.tolist(), "y": self.y.tolist()}


def _check_knots(x: np.ndarray, y: np.ndarray) -> None:
    if x.ndim != 1 or x.shape != y.shape or len(x) < 2:
        raise UnloaderError(f"spline needs matching x and y with at least 2 knots, got {x.shape} and {y.shape}")
    if np.any(np.diff(x) <= 0):
        raise UnloaderError("spline knots x must be strictly increasing")


class SimmSpline:
    """SIMM's natural-looking cubic spline, evaluated exactly as OpenSim's ``SimmSpline``.

    On segment k (x_k ≤ x ≤ x_k+1), with dx = x − x_k:
    f = y_k + dx (b_k + dx (c_k + dx d_k)), f' = b_k + dx (2 c_k + 3 d_k dx),
    f'' = 2 c_k + 6 d_k dx. Outside [x_0, x_n−1]: f = y_end + b_end (x − x_end), f' = b_end,
    f'' = 0. Coefficients follow opensim-core ``SimmSpline::calcCoefficients``.

    Example
    -------
    >>> s = SimmSpline([0.0, 1.0], [1.0, 3.0])
    >>> float(s.value(2.0)), float(s.derivative(-1.0, 1))
    (5.0, 2.0)
    """

    def __init__(self, x, y):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        _check_knots(self.x, self.y)
        self.b, self.c, self.d = _simm_coefficients(self.x, self.y)

    def _segment(self, x):
        return np.minimum(np.maximum(np.searchsorted(self.x, x, side="right") - 1, 0), len(self.x) - 2)  # np.clip's value, without its checks

    def value(self, x):
        x = np.asarray(x, dtype=float)
        k = self._segment(x)
        dx = x - self.x[k]
        inside = self.y[k] + dx * (self.b[k] + dx * (self.c[k] + dx * self.d[k]))
        below = self.y[0] + (x - self.x[0]) * self.b[0]
        above = self.y[-1] + (x - self.x[-1]) * self.b[-1]
        return np.where(x < self.x[0], below, np.where(x > self.x[-1], above, inside))

    def derivative(self, x, order: int):
        _check_order(order)
        x = np.asarray(x, dtype=float)
        k = self._segment(x)
        dx = x - self.x[k]
        if order == 1:
            inside = self.b[k] + dx * (2.0 * self.c[k] + 3.0 * dx * self.d[k])
            below, above = self.b[0], self.b[-1]
        else:
            inside = 2.0 * self.c[k] + 6.0 * dx * self.d[k]
            below = above = 0.0
        return np.where(x < self.x[0], below, np.where(x > self.x[-1], above, inside))

    def evaluate(self, x):
        """(f, f′, f″) at x with one segment search (what ``configuration`` needs)."""
        x = np.asarray(x, dtype=float)
        k = self._segment(x)
        dx = x - self.x[k]
        b, c, d = self.b[k], self.c[k], self.d[k]
        below, above = x < self.x[0], x > self.x[-1]
        outside = below | above
        value = self.y[k] + dx * (b + dx * (c + dx * d))
        slope = b + dx * (2.0 * c + 3.0 * dx * d)
        curvature = 2.0 * c + 6.0 * dx * d
        if outside.any():  # linear extrapolation with the end slopes
            value = np.where(below, self.y[0] + (x - self.x[0]) * self.b[0],
                             np.where(above, self.y[-1] + (x - self.x[-1]) * self.b[-1], value))
            slope = np.where(below, self.b[0], np.where(above, self.b[-1], slope))
            curvature = np.where(outside, 0.0, curvature)
        return value, slope, curvature

    def to_dict(self) -> dict:
        return {"type": "SimmSpline", "x": self.x.tolist(), "y": self.y.tolist()}


def _simm_coefficients(x: np.ndarray, y: np.ndarray):
    """b, c, d of SimmSpline (Forsythe–Malcolm–Moler ``spline``), as in opensim-core."""
    n = len(x)
    b, c, d = np.zeros(n), np.zeros(n), np.zeros(n)
    if n == 2:
        b[:] = (y[1] - y[0]) / (x[1] - x[0])
        return b, c, d
    nm1 = n - 1
    # Tridiagonal system: b diagonal, d off-diagonal, c right-hand side.
    d[0] = x[1] - x[0]
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, nm1):
        d[i] = x[i + 1] - x[i]
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    # End conditions: third derivatives at the ends from divided differences.
    b[0] = -d[0]
    b[nm1] = -d[n - 2]
    c[0] = c[nm1] = 0.0
    if n > 3:
        c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
        c[nm1] = c[n - 2] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
        c[0] = c[0] * d[0] * d[0] / (x[3] - x[0])
        c[nm1] = -c[nm1] * d[n - 2] * d[n - 2] / (x[nm1] - x[n - 4])
    for i in range(1, n):  # forward elimination
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[nm1] /= b[nm1]  # back substitution
    for i in range(nm1 - 1, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[nm1] = (y[nm1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[nm1])
    for i in range(nm1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[nm1] *= 3.0
    d[nm1] = d[n - 2]
    return b, c, d


class GCVSpline:
    """OpenSim 4.6's ``GCVSpline`` with ``error_variance`` 0: the natural interpolating spline
    of degree 2m − 1 (``half_order`` m in 1..4) through the knots (x, y), SI units of the axis.

    Inside [x_0, x_n−1] it is scipy's B-spline interpolant of degree 2m − 1 with derivatives
    m … 2m − 2 zero at both ends (the natural end conditions of Woltring's GCVSPL with zero
    smoothing). Outside, OpenSim continues with the Taylor polynomial of degree m − 1 at the
    end knot: f'' = 0 there for a cubic, f' = f'' = 0 for the linear spline. Matches OpenSim
    4.6 to 1e-15 (tests/model/test_osim_joints.py).

    Example
    -------
    >>> s = GCVSpline([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 0.0, 1.0], degree=3)
    >>> round(float(s.value(1.0)), 12), float(s.derivative(-1.0, 2))
    (1.0, 0.0)
    """

    def __init__(self, x, y, degree: int = 5):
        from scipy.interpolate import make_interp_spline

        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        _check_knots(self.x, self.y)
        if degree not in (1, 3, 5, 7):
            raise UnloaderError(f"GCVSpline degree must be 1, 3, 5 or 7, not {degree}")
        self.degree = int(degree)
        m = (self.degree + 1) // 2
        if len(self.x) < 2 * m:
            raise UnloaderError(f"GCVSpline of degree {degree} needs at least {2 * m} knots, got {len(self.x)}")
        ends = [(k, 0.0) for k in range(m, 2 * m - 1)]
        self._spline = make_interp_spline(self.x, self.y, k=self.degree,
                                          bc_type=(ends, ends) if ends else None)
        self._half_order = m
        # Taylor coefficients f^(k)(x_end) of the extrapolating polynomials, k = 0 .. m-1
        self._ends = [np.array([float(self._spline(xe, k)) for k in range(m)]) for xe in (self.x[0], self.x[-1])]

    def _outside(self, x, order: int, end: int):
        from math import factorial

        h = x - (self.x[0] if end == 0 else self.x[-1])
        taylor = self._ends[end]
        out = np.zeros(np.shape(x))
        for k in range(order, self._half_order):
            out = out + taylor[k] * h ** (k - order) / factorial(k - order)
        return out

    def _eval(self, x, order: int):
        x = np.asarray(x, dtype=float)
        inside = self._spline(np.clip(x, self.x[0], self.x[-1]), order)
        below, above = x < self.x[0], x >= self.x[-1]  # OpenSim: the last knot is already outside
        if below.any() or above.any():
            inside = np.where(below, self._outside(x, order, 0), np.where(above, self._outside(x, order, 1), inside))
        return inside

    def value(self, x):
        return self._eval(x, 0)

    def derivative(self, x, order: int):
        _check_order(order)
        return self._eval(x, order)

    def to_dict(self) -> dict:
        return {"type": "GCVSpline", "x": self.x.tolist(), "y": self.y.tolist(), "degree": self.degree}


def function_from_dict(spec: dict):
    """Rebuild a function from its sidecar dictionary (inverse of ``to_dict``).

    Example
    -------
    >>> float(function_from_dict({"type": "LinearFunction", "coefficients": [2.0, 1.0]}).value(1.0))
    3.0
    """
    kind = spec.get("type")
    if kind == "Constant":
        return Constant(float(spec["value"]))
    if kind == "LinearFunction":
        slope, intercept = spec["coefficients"]
        return LinearFunction(float(slope), float(intercept))
    if kind == "SimmSpline":
        return SimmSpline(spec["x"], spec["y"])
    if kind == "GCVSpline":
        return GCVSpline(spec["x"], spec["y"], int(spec["degree"]))
    if kind == "PiecewiseLinearFunction":
        return PiecewiseLinearFunction(spec["x"], spec["y"])
    if kind == "PolynomialFunction":
        return PolynomialFunction(tuple(spec["coefficients"]))
    if kind == "MultiplierFunction":
        return MultiplierFunction(function_from_dict(spec["function"]), float(spec["scale"]))
    raise UnloaderError(f"unsupported function type {kind!r} in model sidecar")


def _floats(text: str | None) -> list[float]:
    return [float(v) for v in (text or "").split()]


# OpenSim 4.x reads these type names as SimmSpline (Object::renameType in osimCommon).
_SIMM_SPLINE_ALIASES = ("NaturalCubicSpline", "natCubicSpline")


def _gcv_spline_from_xml(element, file):
    """A ``<GCVSpline>``: ``half_order`` m (degree 2m − 1), knots ``x`` and ``y``; only the
    interpolant (``error_variance`` 0) is read."""
    half_order = _floats(element.findtext("half_order")) or [0.0]
    variance = _floats(element.findtext("error_variance")) or [0.0]
    name = element.get("name") or "GCVSpline"
    if variance[0] != 0.0:
        raise UnloaderError(f"GCVSpline {name!r}: error_variance {variance[0]:g} (a smoothing spline) is not "
                            "supported, only the interpolating GCVSpline (error_variance 0)", file=file)
    m = int(half_order[0])
    if m not in (1, 2, 3, 4):
        raise UnloaderError(f"GCVSpline {name!r}: half_order {half_order[0]:g} is not 1, 2, 3 or 4", file=file)
    try:
        return GCVSpline(_floats(element.findtext("x")), _floats(element.findtext("y")), 2 * m - 1)
    except UnloaderError as err:
        raise UnloaderError(f"GCVSpline {name!r}: {err.message}", file=file) from None


def function_from_xml(element, *, file=None):
    """Parse an OpenSim function element (``<SimmSpline>``, ``<Constant>``, ...).

    Example
    -------
    >>> import xml.etree.ElementTree as ET
    >>> function_from_xml(ET.fromstring("<Constant><value>0.5</value></Constant>"))
    Constant(constant=0.5)
    """
    tag = element.tag
    if tag == "Constant":
        return Constant(_floats(element.findtext("value"))[0])
    if tag == "LinearFunction":
        coefficients = _floats(element.findtext("coefficients"))
        return LinearFunction(coefficients[0], coefficients[1] if len(coefficients) > 1 else 0.0)
    if tag in ("SimmSpline", "PiecewiseLinearFunction", *_SIMM_SPLINE_ALIASES):
        x, y = _floats(element.findtext("x")), _floats(element.findtext("y"))
        return PiecewiseLinearFunction(x, y) if tag == "PiecewiseLinearFunction" else SimmSpline(x, y)
    if tag == "GCVSpline":
        return _gcv_spline_from_xml(element, file)
    if tag == "PolynomialFunction":
        return PolynomialFunction(tuple(_floats(element.findtext("coefficients"))))
    if tag == "MultiplierFunction":
        holder = element.find("function")
        inner = list(holder)[0] if holder is not None and len(holder) else None
        if inner is None:
            raise UnloaderError("MultiplierFunction without an inner function", file=file)
        scale = _floats(element.findtext("scale")) or [1.0]
        return MultiplierFunction(function_from_xml(inner, file=file), scale[0])
    raise UnloaderError(f"unsupported OpenSim function <{tag}>", file=file)


def is_identity(f) -> bool:
    """True for f(x) = x (a coordinate that drives its axis directly)."""
    return isinstance(f, LinearFunction) and f.slope == 1.0 and f.intercept == 0.0


def is_negation(f) -> bool:
    """True for f(x) = −x (handled as a joint about the reversed axis)."""
    return isinstance(f, LinearFunction) and f.slope == -1.0 and f.intercept == 0.0
