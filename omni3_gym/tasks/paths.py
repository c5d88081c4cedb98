"""Closed reference paths for path following, as polylines resampled at equal arc length.

Every family returns ``(points, arc_length)``: ``points`` (P, 2) in metres,
counter-clockwise, starting at arc length 0; ``arc_length`` (P,) the arc length
at each point; the closing segment runs from the last point back to the first.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

DEFAULT_POINTS = 1024
_DENSE = 2048  # samples of a curve before resampling at equal arc length


def _resample(curve: np.ndarray, points: int) -> tuple[np.ndarray, np.ndarray, float]:
    closed = np.vstack([curve, curve[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(s[-1])
    target = np.linspace(0.0, length, points, endpoint=False)
    out = np.stack([np.interp(target, s, closed[:, 0]), np.interp(target, s, closed[:, 1])], axis=1)
    return out, target, length


def circle(radius: float = 1.0) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, _DENSE, endpoint=False)
    return np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)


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
    """Square of side ``side`` m whose corners are quarter circles of ``corner_radius`` m."""
    if not 0.0 < corner_radius <= side / 2:
        raise ValueError(f"corner_radius must be in (0, side/2], got {corner_radius!r} for side {side!r}")
    half, rc = side / 2.0, corner_radius
    pieces = []
    centres = [(half - rc, half - rc), (-half + rc, half - rc), (-half + rc, -half + rc), (half - rc, -half + rc)]
    for k, (cx, cy) in enumerate(centres):
        start = k * np.pi / 2
        a = np.linspace(start, start + np.pi / 2, 128, endpoint=False)
        arc = np.stack([cx + rc * np.cos(a), cy + rc * np.sin(a)], axis=1)
        nxt = centres[(k + 1) % 4]
        end = np.array([cx + rc * np.cos(start + np.pi / 2), cy + rc * np.sin(start + np.pi / 2)])
        nxt_start = np.array([nxt[0] + rc * np.cos(start + np.pi / 2), nxt[1] + rc * np.sin(start + np.pi / 2)])
        line = end + np.linspace(0.0, 1.0, 128, endpoint=False)[:, None] * (nxt_start - end)
        pieces += [arc, line]
    curve = np.vstack(pieces)
    # start on the middle of the right side, like the circle
    start_index = int(np.argmin(np.abs(curve[:, 1]) + (curve[:, 0] < 0)))
    return np.roll(curve, -start_index, axis=0)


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
    t = np.linspace(0.0, 2 * np.pi, _DENSE, endpoint=False)
    rho = radius * (1.0 + np.sum(amplitude[:, None] * np.cos(k[:, None] * t + phase[:, None]), axis=0))
    return np.stack([rho * np.cos(t), rho * np.sin(t)], axis=1)


FAMILIES: dict[str, Callable[..., np.ndarray]] = {
    "circle": circle,
    "figure_eight": figure_eight,
    "rounded_square": rounded_square,
    "random": random_curve,
}


_ACCEPTED = {name: frozenset(inspect.signature(fn).parameters) - {"rng"} for name, fn in FAMILIES.items()}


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
    if family == "circle":  # exact: equal angles are equal arc lengths
        radius = float(parameters.get("radius", 1.0))
        t = np.linspace(0.0, 2 * np.pi, points, endpoint=False)
        length = 2 * np.pi * radius
        return np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1), t * radius, length
    if family == "figure_eight":  # a similarity: scale the cached unit curve
        size = float(parameters.get("size", 1.5))
        unit, s, length = _unit_figure_eight(points)
        return unit * size, s * size, length * size
    if family == "random":
        if rng is None:
            raise ValueError("the 'random' path family needs a random generator")
        curve = fn(rng, **parameters)
    else:
        curve = fn(**parameters)
    return _resample(curve, points)


def transform(
    points: np.ndarray, angle: float, offset: Mapping[str, float] | np.ndarray | None = None, reverse: bool = False
) -> np.ndarray:
    """Rotate a polyline by ``angle`` rad about the origin, shift it, and optionally reverse its direction."""
    c, s = np.cos(angle), np.sin(angle)
    out = points @ np.array([[c, s], [-s, c]])
    if offset is not None:
        out = out + np.asarray(offset, dtype=np.float64)
    if reverse:
        out = np.vstack([out[:1], out[:0:-1]])
    return out
