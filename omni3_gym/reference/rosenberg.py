"""Extended Rosenberg constraint embedding (theorem 2.1, eq. 2.8-2.11), generic and batched.

For a system ``M q_ddot = F`` (eq. 2.8) under ``l`` independent second-order
constraints ``A q_ddot = b`` (eq. 2.10), with the first ``l`` coordinates q1
chosen so that ``A1`` (the first ``l`` columns of ``A``) is invertible.

Sign of the M21 term (the seed prints ``+ M21 A1^-1 b`` in the q1 line and
``- M21 A1^-1 b`` in the q2 line). From d'Alembert's principle with admissible
virtual displacements ``delta q1 = -K delta q2``:

    delta q2^T [ -K^T (M11 q1dd + M12 q2dd - F1) + (M21 q1dd + M22 q2dd - F2) ] = 0

and ``q1dd = A1^-1 b - K q2dd`` give

    X q2dd = F2 - K^T F1 + K^T M11 A1^-1 b - M21 A1^-1 b,
    X = K^T M11 K - K^T M12 - M21 K + M22,

so the term is ``- M21 A1^-1 b`` in the q2 line, and the q1 line is
``q1dd = A1^-1 b - K q2dd`` with that same bracket: the ``+`` in the seed's q1 line
is a misprint. ``tests/reference/test_rosenberg.py`` checks this against a
Lagrange-multiplier solve on a system with ``M12 != 0``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def embed(M: ArrayLike, A: ArrayLike, b: ArrayLike, F: ArrayLike, l: int | None = None) -> np.ndarray:
    """Accelerations by theorem 2.1.

    Args:
        M: (..., n, n) symmetric positive-definite inertia matrix (eq. 2.8).
        A: (..., l, n) constraint matrix of ``A q_ddot = b`` (eq. 2.10).
        b: (..., l) constraint right-hand side.
        F: (..., n) generalised forces (eq. 2.9), external inputs included.
        l: number of constraints (defaults to ``A.shape[-2]``); q1 = q[:l].

    Returns:
        q_ddot, shape (..., n), ordered as q = [q1, q2].
    """
    M = np.asarray(M, dtype=np.float64)
    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    F = np.asarray(F, dtype=np.float64)
    if l is None:
        l = A.shape[-2]
    n = M.shape[-1]
    if not 0 < l < n:
        raise ValueError(f"need 0 < l < n, got l={l}, n={n}")
    M11, M12 = M[..., :l, :l], M[..., :l, l:]
    M21, M22 = M[..., l:, :l], M[..., l:, l:]
    A1, A2 = A[..., :, :l], A[..., :, l:]
    F1, F2 = F[..., :l], F[..., l:]
    K = np.linalg.solve(A1, A2)  # item (6): K = A1^-1 A2
    c = np.linalg.solve(A1, b[..., None])[..., 0]  # A1^-1 b
    KT = np.swapaxes(K, -1, -2)
    X = KT @ M11 @ K - KT @ M12 - M21 @ K + M22  # item (7)
    rhs = (
        F2
        + (KT @ (M11 @ c[..., None]))[..., 0]
        - (KT @ F1[..., None])[..., 0]
        - (M21 @ c[..., None])[..., 0]  # sign derived in the module docstring
    )
    q2dd = np.linalg.solve(X, rhs[..., None])[..., 0]  # eq. 2.11, q2 line
    q1dd = c - (K @ q2dd[..., None])[..., 0]  # from A q_ddot = b
    return np.concatenate([q1dd, q2dd], axis=-1)


def lagrange_multiplier_solve(M: ArrayLike, A: ArrayLike, b: ArrayLike, F: ArrayLike) -> np.ndarray:
    """Reference solve of ``[[M, -A^T], [A, 0]] [q_ddot; lam] = [F; b]``; returns q_ddot (..., n)."""
    M = np.asarray(M, dtype=np.float64)
    A = np.asarray(A, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    F = np.asarray(F, dtype=np.float64)
    n, l = M.shape[-1], A.shape[-2]
    shape = np.broadcast_shapes(M.shape[:-2], A.shape[:-2], b.shape[:-1], F.shape[:-1])
    kkt = np.zeros(shape + (n + l, n + l))
    kkt[..., :n, :n] = M
    kkt[..., :n, n:] = -np.swapaxes(A, -1, -2)
    kkt[..., n:, :n] = A
    rhs = np.concatenate([np.broadcast_to(F, shape + (n,)), np.broadcast_to(b, shape + (l,))], axis=-1)
    return np.linalg.solve(kkt, rhs[..., None])[..., :n, 0]
