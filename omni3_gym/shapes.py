"""Checks of the batched arrays the public functions take: a wrong shape is named with its argument.

Every array of the package has a leading batch shape ``...`` and a last axis of fixed size (3 for a pose, a twist,
wheel speeds or torques). NumPy's own messages for such misuse name neither argument ("operands could not be
broadcast together with shapes (4,3) (2,3)", "index 2 is out of bounds"), or none is raised at all: an array
(..., 2) taken as a pose reads its heading from the wrong place.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

ONE_ROW_EACH = "give one row per robot, or one for all"


def batch_shape(hint: str = ONE_ROW_EACH, **arrays: np.ndarray) -> tuple[int, ...]:
    """The leading (batch) shape the arrays' leading axes broadcast to, each array's last axis left out; a
    ValueError naming every array and its shape, then ``hint``, where they do not broadcast."""
    return _common_batch(hint, {name: (array.shape[:-1], array.shape) for name, array in arrays.items()})


def _common_batch(hint: str, batches: dict[str, tuple[tuple[int, ...], tuple[int, ...]]]) -> tuple[int, ...]:
    """The shape the batches broadcast to, from each argument's name -> (its batch shape, its shape as given); a
    ValueError naming every argument with its shape as given, then ``hint``, where they do not broadcast."""
    try:
        return np.broadcast_shapes(*(batch for batch, _ in batches.values()))
    except ValueError:
        shapes = ", ".join(f"{name} {given}" for name, (_, given) in batches.items())
        raise ValueError(f"{shapes} do not broadcast to one batch: {hint}") from None


def real_array(name: str, value: ArrayLike, expected: str) -> np.ndarray:
    """``value`` as a float64 array; a ValueError naming ``name`` and the ``expected`` shape unless it holds real
    numbers (bools, complex numbers, strings and ragged lists are not converted silently)."""
    try:
        raw = np.asarray(value)
    except ValueError:  # a ragged list
        raw = np.asarray(None)
    if raw.dtype.kind not in "fiu":
        raise ValueError(f"{name} must hold real numbers {expected}, got {value!r}")
    return raw.astype(np.float64, copy=False)


def triples(**arrays: ArrayLike) -> list[np.ndarray]:
    """The arrays as float64, each checked to be (..., 3) and all their batches to broadcast together.

    A ValueError names the argument whose shape is wrong ("velocity must have shape (..., 3), got (4, 2)"), or
    every argument with its shape where the batches do not broadcast (``batch_shape``), or one that is not real
    numbers (``real_array``).
    """
    out = []
    for name, value in arrays.items():
        array = real_array(name, value, "(..., 3)")
        if array.shape[-1:] != (3,):
            raise ValueError(f"{name} must have shape (..., 3), got {array.shape}")
        out.append(array)
    if any(array.shape != out[0].shape for array in out[1:]):  # the common case, equal shapes, costs no more
        batch_shape(ONE_ROW_EACH, **dict(zip(arrays, out, strict=True)))
    return out


def angles_and_triples(angle_name: str, angle: ArrayLike, **arrays: ArrayLike) -> tuple[np.ndarray, list[np.ndarray]]:
    """``angle`` (...,) and ``triples(**arrays)``, all broadcast to their one batch shape (a ValueError names every
    argument with its shape where they do not broadcast)."""
    triple_arrays = triples(**arrays)
    angles = real_array(angle_name, angle, "(...,)")
    if all(array.shape[:-1] == angles.shape for array in triple_arrays):
        return angles, triple_arrays
    batches = {angle_name: (angles.shape, angles.shape)}  # a batch of angles: no last axis to leave out
    batches |= {name: (array.shape[:-1], array.shape) for name, array in zip(arrays, triple_arrays, strict=True)}
    shape = _common_batch("give one angle per row, or one for all", batches)
    return np.broadcast_to(angles, shape), [np.broadcast_to(array, shape + (3,)) for array in triple_arrays]
