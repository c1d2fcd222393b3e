"""Leave-one-point-out algebra of the effect design: orthonormal bases, the 3×3 blocks of
the hat matrix, PRESS, and the groups of re-measured configurations that leave together.

A point's three coordinates always leave together (the blocks of the hat matrix, no refits).

No kriging and no KRL here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SAME_CONFIGURATION_DEG", "configuration_groups"]

def _orth(G: np.ndarray):
    """Orthonormal basis of the column space of G (columns scaled first)."""
    if G.shape[1] == 0:
        return np.zeros((G.shape[0], 0)), np.zeros((0, 0)), np.ones(0)
    norms = np.linalg.norm(G, axis=0)
    norms[norms == 0] = 1.0
    q, r = np.linalg.qr(G / norms)
    return q, r, norms


def _orthonormal(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis of a few well-conditioned columns, through their Cholesky factor
    (a Householder QR costs more than the whole step for k ≤ 4)."""
    L = np.linalg.cholesky(A.T @ A)
    return np.linalg.solve(L, A.T).T


def _hat_blocks(q: np.ndarray) -> np.ndarray:
    """3×3 diagonal blocks (N, 3, 3) of the hat matrix ``Q·Qᵀ`` (rows grouped by point)."""
    qp = q.reshape(-1, 3, q.shape[1])
    return np.einsum("nik,njk->nij", qp, qp)


def _loo_sq(blocks: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``|(I − H_ii)⁻¹·e_i|²`` summed over the last two axes: blocks (..., N, 3, 3), e (..., N, 3).

    Cramer's rule on the 3×3 blocks, vectorised (numpy's batched solve costs ~50× more
    for millions of 3×3 systems)."""
    a = -blocks
    a[..., 0, 0] += 1.0
    a[..., 1, 1] += 1.0
    a[..., 2, 2] += 1.0
    c0 = np.cross(a[..., 1, :], a[..., 2, :])
    c1 = np.cross(a[..., 2, :], a[..., 0, :])
    c2 = np.cross(a[..., 0, :], a[..., 1, :])
    det = np.einsum("...i,...i->...", a[..., 0, :], c0)
    # inverse = [c0 c1 c2] (columns) / det
    x = (c0 * e[..., 0:1] + c1 * e[..., 1:2] + c2 * e[..., 2:3]) / det[..., None]
    return np.sum(x * x, axis=(-2, -1))


def _press(e: np.ndarray, blocks: np.ndarray) -> float:
    """Sum of squared leave-one-point-out residuals: ``e_i(−i) = (I − H_ii)⁻¹·e_i``."""
    return float(_loo_sq(blocks, e.reshape(-1, 3)))


#: Configurations whose six axis values agree within this (deg) leave the family test's
#: cross-validation together (a re-measured point must not predict its twin).
SAME_CONFIGURATION_DEG = 0.05


def configuration_groups(axes_rad: np.ndarray, tol_deg: float = SAME_CONFIGURATION_DEG) -> np.ndarray:
    """Group label of every point (N,): points whose axes agree within ``tol_deg`` (linked
    transitively) share one."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    deg = np.degrees(np.asarray(axes_rad, dtype=float))
    n = len(deg)
    pairs = cKDTree(deg).query_pairs(tol_deg, p=np.inf, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else \
        coo_matrix((n, n))
    return connected_components(graph, directed=False)[1]
