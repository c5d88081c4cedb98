"""Theorem 2.1 on generic systems, including M12 != 0, against a Lagrange-multiplier solve."""

import numpy as np

from omni3_gym.reference.rosenberg import embed, lagrange_multiplier_solve


def random_system(rng, batch, n, l):
    G = rng.normal(size=(batch, n, n))
    M = G @ np.swapaxes(G, -1, -2) + n * np.eye(n)  # SPD with dense off-diagonal blocks
    A = rng.normal(size=(batch, l, n))
    A[..., :l] = 3 * np.eye(l) + 0.3 * A[..., :l]  # A1 well conditioned, as assumption 2.2 asks
    b = rng.normal(size=(batch, l))
    F = rng.normal(size=(batch, n))
    return M, A, b, F


def relative_error(a, b):
    return np.max(np.abs(a - b) / (np.abs(b).max(axis=-1, keepdims=True) + 1e-300))


def test_embedding_matches_kkt_with_coupled_inertia():
    rng = np.random.default_rng(0)
    for n, l in [(6, 3), (5, 2), (4, 1)]:
        M, A, b, F = random_system(rng, 1000, n, l)
        assert np.abs(M[:, :l, l:]).min() > 0  # M12 != 0 everywhere
        qdd = embed(M, A, b, F, l)
        assert relative_error(qdd, lagrange_multiplier_solve(M, A, b, F)) < 1e-10
        np.testing.assert_allclose(np.einsum("bij,bj->bi", A, qdd), b, atol=1e-10)


def test_seed_printed_plus_sign_in_q1_line_is_wrong():
    """The seed's eq. 2.11 q1 line carries ``+ M21 A1^-1 b``; the derived sign is ``-``."""
    rng = np.random.default_rng(1)
    M, A, b, F = random_system(rng, 200, 6, 3)
    l = 3
    M11, M12, M21, M22 = M[:, :l, :l], M[:, :l, l:], M[:, l:, :l], M[:, l:, l:]
    A1, A2 = A[:, :, :l], A[:, :, l:]
    K = np.linalg.solve(A1, A2)
    c = np.linalg.solve(A1, b[..., None])[..., 0]
    KT = np.swapaxes(K, -1, -2)
    X = KT @ M11 @ K - KT @ M12 - M21 @ K + M22
    base = F[:, l:] + np.einsum("bij,bj->bi", KT @ M11, c) - np.einsum("bij,bj->bi", KT, F[:, :l])
    m21c = np.einsum("bij,bj->bi", M21, c)
    printed_q1 = c - np.einsum("bij,bj->bi", K @ np.linalg.inv(X), base + m21c)
    reference = lagrange_multiplier_solve(M, A, b, F)[:, :l]
    assert relative_error(printed_q1, reference) > 1e-3
    assert relative_error(embed(M, A, b, F, l)[:, :l], reference) < 1e-10


def test_embedding_without_constraint_coupling_reduces_to_m_inverse():
    """With A2 = 0 the constraint fixes q1dd = A1^-1 b; q2 then follows M22 alone when M12 = 0."""
    rng = np.random.default_rng(2)
    n, l = 5, 2
    M = np.diag(rng.uniform(1, 2, n))
    A = np.zeros((l, n))
    A[:, :l] = np.diag([2.0, -3.0])
    b, F = rng.normal(size=l), rng.normal(size=n)
    qdd = embed(M, A, b, F, l)
    np.testing.assert_allclose(qdd[:l], b / np.array([2.0, -3.0]))
    np.testing.assert_allclose(qdd[l:], F[l:] / np.diag(M)[l:])
