"""Closed reference paths for path following, as polylines resampled at equal arc length.

Every family returns ``(points, arc_length)``: ``points`` (P, 2) in metres,
counter-clockwise, starting at arc length 0; ``arc_length`` (P,) the arc length
at each point; the closing segment runs from the last point back to the first.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from omni3_gym.jit import as_int, compiled, larger

DEFAULT_POINTS = 1024
_DENSE = 2048  # samples of a curve before resampling at equal arc length


@compiled
def _resample_kernel(curve, points, out, arc, cumulative):  # pragma: no cover - compiled
    """Points at equal arc length along the closed polyline ``curve`` (M, 2); returns the length.
    ``cumulative`` (M + 1,) is scratch, given by the caller: an allocation here compiles one of its own."""
    m = curve.shape[0]
    cumulative[0] = 0.0
    for i in range(m):
        j = i + 1 if i + 1 < m else 0
        dx, dy = curve[j, 0] - curve[i, 0], curve[j, 1] - curve[i, 1]
        cumulative[i + 1] = cumulative[i] + math.sqrt(dx * dx + dy * dy)
    length = cumulative[m]
    seg = 0
    for p in range(points):
        target = length * p / points
        while cumulative[seg + 1] < target:
            seg += 1
        j = seg + 1 if seg + 1 < m else 0
        span = cumulative[seg + 1] - cumulative[seg]
        f = (target - cumulative[seg]) / span if span > 0 else 0.0
        out[p, 0] = curve[seg, 0] + f * (curve[j, 0] - curve[seg, 0])
        out[p, 1] = curve[seg, 1] + f * (curve[j, 1] - curve[seg, 1])
        arc[p] = target
    return length


def _resample(curve: np.ndarray, points: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Closed polyline ``curve`` (M, 2) resampled at ``points`` equal arc lengths: (points, arc length, length)."""
    out = np.empty((points, 2))
    arc = np.empty(points)
    curve = np.ascontiguousarray(curve, dtype=np.float64)
    length = _resample_kernel(curve, points, out, arc, np.empty(curve.shape[0] + 1))
    return out, arc, float(length)


@functools.lru_cache(maxsize=8)
def _unit_circle(points: int) -> np.ndarray:
    """(points, 2) cos and sin of ``points`` equal angles from 0, read-only (shared by every caller)."""
    t = np.linspace(0.0, 2 * np.pi, points, endpoint=False)
    table = np.stack([np.cos(t), np.sin(t)], axis=1)
    table.flags.writeable = False
    return table


@functools.lru_cache(maxsize=8)
def _writable_unit_circle(points: int) -> np.ndarray:
    """``_unit_circle`` as a writable array (that no caller writes), of the type of the other paths a
    compiled kernel places: numba types a read-only array apart."""
    return _unit_circle(points).copy()


@functools.lru_cache(maxsize=8)
def _unit_circle_path(points: int) -> tuple[np.ndarray, np.ndarray, float]:
    """The unit circle as a path: ``(points, arc length, length)``; equal angles are equal arc lengths."""
    return _unit_circle(points), np.arange(points) * (2 * np.pi / points), 2 * np.pi


def circle(radius: float = 1.0) -> np.ndarray:
    return radius * _unit_circle(_DENSE)


@functools.lru_cache(maxsize=8)
def _unit_figure_eight(points: int) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.linspace(0.0, 2 * np.pi, 8 * _DENSE, endpoint=False)
    d = 1.0 + np.sin(t) ** 2
    return _resample(np.stack([np.cos(t) / d, np.sin(t) * np.cos(t) / d], axis=1), points)


def figure_eight(size: float = 1.5) -> np.ndarray:
    """Lemniscate of Bernoulli with half-width ``size`` m."""
    t = np.linspace(0.0, 2 * np.pi, _DENSE, endpoint=False)
    d = 1.0 + np.sin(t) ** 2
    return np.stack([size * np.cos(t) / d, size * np.sin(t) * np.cos(t) / d], axis=1)


def rounded_square(side: float = 2.0, corner_radius: float = 0.3) -> np.ndarray:
    """Square of side ``side`` m whose corners are quarter circles of ``corner_radius`` m (dense samples)."""
    points, _, _ = _rounded_square_exact(side, corner_radius, _DENSE)
    return points


def _rounded_square_exact(side: float, corner_radius: float, points: int) -> tuple[np.ndarray, np.ndarray, float]:
    if not 0.0 < corner_radius <= side / 2:
        raise ValueError(
            f"path parameter 'corner_radius' must be in (0, side / 2], got {corner_radius!r} for side {side!r}"
        )
    out = np.empty((points, 2))
    arc = np.empty(points)
    length = _rounded_square_kernel(float(side), float(corner_radius), out, arc)
    return out, arc, float(length)


@compiled
def _rounded_square_kernel(side, rc, out, arc):  # pragma: no cover - compiled
    """Points at exactly equal arc length, counter-clockwise from the middle of the right side."""
    half = 0.5 * side
    straight = side - 2.0 * rc
    quarter = 0.5 * np.pi * rc
    length = 4.0 * straight + 4.0 * quarter
    n = out.shape[0]
    # the four sides' directions, as scalars: NumPy's array functions compile functions of their own
    quarter_turn = 0.5 * np.pi
    side_cos = (math.cos(0.0), math.cos(quarter_turn), math.cos(2.0 * quarter_turn), math.cos(3.0 * quarter_turn))
    side_sin = (math.sin(0.0), math.sin(quarter_turn), math.sin(2.0 * quarter_turn), math.sin(3.0 * quarter_turn))
    for p in range(n):
        s = length * p / n
        arc[p] = s
        # unroll to the right side's middle, then eight pieces: corner, side, corner, ...
        s += 0.5 * straight
        if s >= length:  # the lower half of the right side closes the loop
            s -= length
        piece = 0
        while True:
            span = straight if piece % 2 == 0 else quarter
            if s <= span or piece == 7:
                break
            s -= span
            piece += 1
        side_index = piece // 2  # 0 right, 1 top, 2 left, 3 bottom
        c, d = side_cos[side_index], side_sin[side_index]
        if piece % 2 == 0:
            # along a side: from its start (rotated right-side start (half, -half + rc)) upwards
            bx, by = half, -half + rc + s
        else:
            angle = s / rc
            bx, by = half - rc + rc * math.cos(angle), half - rc + rc * math.sin(angle)
        out[p, 0] = c * bx - d * by
        out[p, 1] = d * bx + c * by
    return length


def random_curve(
    rng: np.random.Generator, radius: float = 1.0, harmonics: int = 4, roughness: float = 0.25
) -> np.ndarray:
    """A smooth star-shaped closed curve: radius ``radius (1 + sum a_k cos(k phi + c_k))``.

    Coefficients decay as ``1/k²`` and are scaled so the radius stays within
    ``[1 - roughness, 1 + roughness] * radius``; the curve is smooth at any draw.
    """
    k = np.arange(2, harmonics + 2)
    amplitude = rng.uniform(-1.0, 1.0, size=k.size) / k**2
    amplitude *= roughness / max(np.abs(amplitude).sum(), 1e-12)
    phase = rng.uniform(0.0, 2 * np.pi, size=k.size)
    curve = np.empty((_DENSE, 2))
    work = np.empty((k.size, 4))
    _star_curve(k.astype(np.float64), amplitude, phase, float(radius), _unit_circle(_DENSE), work, curve)
    return curve


@compiled
def _star_curve(k, amplitude, phase, radius, unit_circle, work, out):  # pragma: no cover - compiled
    """rho(t) = radius (1 + sum a_h cos(k_h t + c_h)) at the n angles t_i = 2 pi i / n of ``unit_circle``
    (n, 2: cos t, sin t). cos(k t_i) is the table's entry k i mod n, so no trigonometric call per point.
    ``work`` (H, 4) is scratch, given by the caller: per harmonic the phase's cosine and sine, then k i mod n
    and its step k mod n, as floats (an array made here, or NumPy's array functions, would each compile a
    function of their own on first use)."""
    n = out.shape[0]
    harmonics = k.shape[0]
    for h in range(harmonics):
        work[h, 0], work[h, 1] = math.cos(phase[h]), math.sin(phase[h])
        work[h, 2], work[h, 3] = 0.0, float(as_int(k[h]) % n)
    for i in range(n):
        rho = 1.0
        for h in range(harmonics):
            j = as_int(work[h, 2])
            rho += amplitude[h] * (unit_circle[j, 0] * work[h, 0] - unit_circle[j, 1] * work[h, 1])
            j += as_int(work[h, 3])
            work[h, 2] = float(j - n if j >= n else j)
        out[i, 0] = radius * rho * unit_circle[i, 0]
        out[i, 1] = radius * rho * unit_circle[i, 1]


FAMILIES: dict[str, Callable[..., np.ndarray]] = {
    "circle": circle,
    "figure_eight": figure_eight,
    "rounded_square": rounded_square,
    "random": random_curve,
}


_ACCEPTED = {name: frozenset(inspect.signature(fn).parameters) - {"rng"} for name, fn in FAMILIES.items()}
_DEFAULTS = {
    name: {k: p.default for k, p in inspect.signature(fn).parameters.items() if p.default is not p.empty}
    for name, fn in FAMILIES.items()
}
# families that are one cached unit path scaled: family -> (the parameter that scales it, the unit path)
_SCALED_UNITS: dict[str, tuple[str, Callable[[int], tuple[np.ndarray, np.ndarray, float]]]] = {
    "circle": ("radius", _unit_circle_path),
    "figure_eight": ("size", _unit_figure_eight),
}


def _scaled_unit(
    family: str, points: int, parameters: Mapping[str, Any]
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``(unit points, unit arc length, unit length, scale)`` of a family in ``_SCALED_UNITS``."""
    name, unit_path = _SCALED_UNITS[family]
    return (*unit_path(points), float(parameters.get(name, _DEFAULTS[family][name])))


def make_path(
    family: str,
    rng: np.random.Generator | None = None,
    points: int = DEFAULT_POINTS,
    **parameters: Any,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Polyline of a family: ``(points (P, 2) m, arc length (P,) m, total length m)``.

    ``parameters`` go to the family function (``radius``, ``size``, ``side``,
    ``corner_radius``, ``harmonics``, ``roughness``); an unknown one raises naming it.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown path family {family!r}; families: {sorted(FAMILIES)}")
    fn = FAMILIES[family]
    accepted = _ACCEPTED[family]
    unknown = sorted(set(parameters) - accepted)
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown} for path family {family!r}; accepted: {sorted(accepted)}")
    for name, value in parameters.items():
        if not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value) or value <= 0:
            raise ValueError(f"path parameter {name!r} must be a finite number > 0, got {value!r}")
    if family in _SCALED_UNITS:  # a similarity: scale the cached unit path
        unit, arc, unit_length, scale = _scaled_unit(family, points, parameters)
        return unit * scale, arc * scale, unit_length * scale
    if family == "rounded_square":  # exact: straight pieces and arcs at equal arc length
        given = _DEFAULTS[family] | parameters
        return _rounded_square_exact(float(given["side"]), float(given["corner_radius"]), points)
    if family == "random":
        if rng is None:
            raise ValueError("the 'random' path family needs a random generator")
        curve = fn(rng, **parameters)
    else:
        curve = fn(**parameters)
    return _resample(curve, points)


def transform(
    points: np.ndarray,
    angle: float,
    offset: Sequence[float] | np.ndarray | None = None,
    reverse: bool = False,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Rotate a polyline (P, 2) by ``angle`` rad about the origin, shift it, and optionally reverse its
    direction (the start point stays first). Writes into ``out`` (P, 2) if given, e.g. a row of a batch buffer."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"a path's points must have shape (P, 2), got {points.shape}")
    if out is None:
        out = np.empty_like(points)
    elif out.shape != points.shape or out.dtype != np.float64:  # the compiled placement writes every point
        raise ValueError(f"out must be a {points.shape} float64 array like the points, got {out.shape} {out.dtype}")
    shift = np.zeros(2) if offset is None else np.asarray(offset, dtype=np.float64)
    if shift.shape != (2,) or not np.all(np.isfinite(shift)):
        raise ValueError(f"a path offset must be two finite numbers (x, y) in m, got {offset!r}")
    _place_kernel(points, 1.0, math.cos(angle), math.sin(angle), shift[0], shift[1], reverse, out)
    return out


@compiled
def _place_kernel(points, scale, c, s, shift_x, shift_y, reverse, out):  # pragma: no cover - compiled
    """out[p] = R(c, s) (scale points[q]) + shift, with q = p or, reversed, the points after the start backwards."""
    n = points.shape[0]
    for p in range(n):
        q = n - p if reverse and p > 0 else p
        x, y = scale * points[q, 0], scale * points[q, 1]
        out[p, 0] = c * x - s * y + shift_x
        out[p, 1] = s * x + c * y + shift_y


def sample_into(out: np.ndarray, family: str, parameters: Mapping[str, float], rng: np.random.Generator) -> float:
    """Draw a path of ``family`` with ``parameters`` into ``out`` (P, 2), turned by an angle uniform in
    [-pi, pi) and reversed with probability 1/2 (drawn from ``rng`` in that order, after the shape's
    own draws); returns its length in m.

    The same path as ``make_path`` followed by ``transform``, with neither temporaries nor
    the checks of user input: for the environment's resets, whose parameters it draws itself.
    """
    points = out.shape[0]
    if family in _SCALED_UNITS:
        shape, _, unit_length, scale = _scaled_unit(family, points, parameters)
        length = unit_length * scale
    else:
        shape, _, length = make_path(family, rng, points, **parameters)
        scale = 1.0
    angle = float(rng.uniform(-np.pi, np.pi))
    reverse = bool(rng.random() < 0.5)
    _place_kernel(shape, float(scale), math.cos(angle), math.sin(angle), 0.0, 0.0, reverse, out)
    return float(length)


FAMILY_CODES = {name: code for code, name in enumerate(FAMILIES)}
CIRCLE, FIGURE_EIGHT, ROUNDED_SQUARE, RANDOM = (FAMILY_CODES[name] for name in FAMILIES)
_RANDOM_HARMONICS = np.arange(2, _DEFAULTS["random"]["harmonics"] + 2, dtype=np.float64)


def shape_draws(family: str) -> int:
    """How many uniform draws ``sample_into`` makes for ``family``'s shape (a random curve's amplitudes,
    then its phases), before the angle and the reversal."""
    return 2 * len(_RANDOM_HARMONICS) if family == "random" else 0


def sample_rows_into(
    out: np.ndarray, rows: np.ndarray, codes: np.ndarray, scales: np.ndarray, uniforms: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``sample_into`` for many paths at once, from draws already made: row ``rows[k]`` of ``out`` (N, P, 2)
    gets a path of family ``FAMILY_CODES`` ``codes[k]`` whose one parameter (radius, size or side) is
    ``scales[k]``, from the uniforms in [0, 1) ``uniforms[k]`` (R, W) that ``sample_into`` would draw in
    turn: the shape's (``shape_draws``), the angle's, the reversal's. The paths are bit for bit what
    ``sample_into`` places; returns their lengths (R,) m and the headings (R,) rad of their first segments."""
    points = out.shape[1]
    lengths, headings = np.empty(len(rows)), np.empty(len(rows))
    unit_eight, _, eight_length = _unit_figure_eight(points)
    harmonics = len(_RANDOM_HARMONICS)
    # the kernel's scratch, made here: an array made in compiled code compiles an allocation of its own
    scratch = (
        np.empty((_DENSE, 2)), np.empty(_DENSE + 1), np.empty((harmonics, 4)), np.empty((points, 2)),
        np.empty(points), np.empty(harmonics), np.empty(harmonics),
    )  # fmt: skip
    _sample_rows_kernel(
        codes, scales, uniforms, _writable_unit_circle(points), unit_eight, eight_length,
        _unit_circle(_DENSE), _RANDOM_HARMONICS, float(_DEFAULTS["random"]["roughness"]),
        float(_DEFAULTS["rounded_square"]["corner_radius"]), out, rows, lengths, headings, scratch,
    )  # fmt: skip
    return lengths, headings


@compiled
def _sample_rows_kernel(
    codes,
    scales,
    uniforms,
    unit_circle,
    unit_eight,
    eight_length,
    dense_circle,
    harmonics,
    roughness,
    corner_radius,
    out,
    rows,
    lengths,
    headings,
    scratch,
):  # pragma: no cover - compiled
    """``sample_rows_into``'s work; every value by the operations of ``sample_into``'s, in their order
    (``Generator.uniform(low, high)`` is ``low + (high - low) u``). ``scratch``: the dense curve (D, 2), its
    cumulative length (D + 1,), ``_star_curve``'s work (H, 4), the shape (P, 2) and its arc lengths
    (P,), the amplitudes (H,) and the phases (H,)."""
    n_harmonics = harmonics.shape[0]
    dense, cumulative, work, shape, arc, amplitude, phase = scratch
    n_points = shape.shape[0]
    two_pi = np.pi - -np.pi
    for r in range(rows.shape[0]):
        i, code, scale = rows[r], codes[r], scales[r]
        at = 0
        if code == RANDOM:  # random_curve's coefficients, its sum in numpy's order for four terms
            total = 0.0
            for h in range(n_harmonics):
                amplitude[h] = (-1.0 + 2.0 * uniforms[r, h]) / (harmonics[h] * harmonics[h])
                total += abs(amplitude[h])
            factor = roughness / larger(total, 1e-12)
            for h in range(n_harmonics):
                amplitude[h] *= factor
                phase[h] = 0.0 + two_pi * uniforms[r, n_harmonics + h]
            at = 2 * n_harmonics
        angle = -np.pi + two_pi * uniforms[r, at]
        reverse = uniforms[r, at + 1] < 0.5
        # one call site a kernel, on arrays of one type: each call site costs its own compilation
        source, factor = shape, 1.0
        if code == CIRCLE:
            source, factor = unit_circle, scale
            lengths[r] = 2 * np.pi * scale
        elif code == FIGURE_EIGHT:
            source, factor = unit_eight, scale
            lengths[r] = eight_length * scale
        elif code == ROUNDED_SQUARE:
            lengths[r] = _rounded_square_kernel(scale, corner_radius, shape, arc)
        else:
            _star_curve(harmonics, amplitude, phase, scale, dense_circle, work, dense)
            lengths[r] = _resample_kernel(dense, n_points, shape, arc, cumulative)
        _place_kernel(source, factor, math.cos(angle), math.sin(angle), 0.0, 0.0, reverse, out[i])
        headings[r] = math.atan2(out[i, 1, 1] - out[i, 0, 1], out[i, 1, 0] - out[i, 0, 0])
