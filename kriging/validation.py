"""Cross-validation without refits, and selection of the correlation model.

For universal kriging with a GLS trend the residual of leaving out a set ``I`` of sites
(``theta``, nugget fixed; ``beta`` re-estimated) is, with the top-left block
``P = Rt^-1 - Rt^-1 F (F^T Rt^-1 F)^-1 F^T Rt^-1`` of the inverse of the bordered matrix
``[[Rt, F], [F^T, 0]]`` (Dubrule 1983)::

    y_I - yhat_I(-I) = (P_II)^-1 (P y)_I,      P y = gamma

so leave-one-out is ``gamma_i / P_ii`` and its variance ``sigma2 / P_ii``.  ``P`` is formed
from the fitted model's factors (``Rt^-1`` from ``C``, ``Rt^-1 F (F^T Rt^-1 F)^-1 F^T Rt^-1 =
H H^T`` with ``H = C^-T Q``) in O(m^3) -- no refits.  The correlation parameters are those
fitted on all the data (the usual practice; ``kfold_residuals(..., refit=True)`` re-runs the
whole fit per fold for an honest estimate including the parameter search).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from .crosscorr import blas_single_thread
from .lapack import trtri_lower
from .model import Kriging

__all__ = ["loo_residuals", "kfold_residuals", "error_stats", "fold_indices"]


def _inverse_factor(C) -> np.ndarray:
    """``C^-1`` of the lower-triangular factor (one m x m copy, ~m^3/3 flops)."""
    Ci, info = trtri_lower(C)
    if info != 0:  # pragma: no cover - C came from a successful Cholesky
        raise np.linalg.LinAlgError("inverse of the Cholesky factor failed")
    return Ci


def _H(st):
    Q, _ = np.linalg.qr(st.Ft)
    return solve_triangular(st.C, Q, lower=True, trans="T", check_finite=False)


def _P_blocks(st, blocks):
    """Yield ``(idx, P[idx, idx])`` for index blocks of ``P = Rt^-1 - H H^T`` (see the module
    docstring) without forming P: ``Rt^-1[idx, idx] = X^T X`` with ``X`` the columns ``idx``
    of ``C^-1``."""
    H = _H(st)
    Ci = _inverse_factor(st.C)
    for idx in blocks:
        X = Ci[:, idx]
        yield idx, X.T @ X - H[idx] @ H[idx].T


def _P_diagonal(st) -> np.ndarray:
    """Diagonal of ``P``: squared column norms of ``C^-1`` minus the row norms of ``H``."""
    H = _H(st)
    Ci = _inverse_factor(st.C)
    return np.einsum("ij,ij->j", Ci, Ci) - np.sum(H * H, axis=1)


def _check_model(model):
    if not isinstance(model, Kriging) or not hasattr(model, "states_"):
        raise ValueError("expected a fitted kriging.Kriging model")


def _shape_out(model, a):
    return a[:, 0] if model._y_1d else a


def loo_residuals(model: Kriging, return_variance: bool = False):
    """Closed-form leave-one-out residuals ``y_i - yhat_(-i)(x_i)`` of a fitted model.

    Parameters
    ----------
    model : fitted :class:`~kriging.Kriging`
    return_variance : bool
        Also return the kriging variance of each LOO prediction error, ``sigma2 / P_ii``
        (output units squared).

    Returns
    -------
    residuals : ndarray (m, p) (or (m,) for a model fitted with 1-D ``Y``), output units
    variance : ndarray, same shape, only with ``return_variance``
    """
    _check_model(model)
    m, p = model.Y_.shape
    res = np.empty((m, p))
    var = np.empty((m, p))
    if model.gamma_ is None:
        # method='local': each site left out of its local neighbourhood
        for g, st, lp in zip(model.groups_, model.states_, model.local_):
            res[:, g] = lp.loo(model.Y_[:, g], model.F_, st.beta)
            var[:, g] = np.nan
    else:
        model._ensure_factors()
    with blas_single_thread():
        for g, st in zip(model.groups_, model.states_):
            if st.gamma is None:
                continue
            d = _P_diagonal(st)
            res[:, g] = st.gamma / d[:, None]
            var[:, g] = st.sigma2[None, :] / d[:, None]
    res *= model.Y_std_
    var *= model.Y_std_ ** 2
    if return_variance:
        return _shape_out(model, res), _shape_out(model, var)
    return _shape_out(model, res)


def fold_indices(m: int, k: int, seed: int = 0) -> list[np.ndarray]:
    """Deterministic (seeded) partition of ``range(m)`` into ``k`` folds."""
    if not 2 <= k <= m:
        raise ValueError(f"k must be in [2, {m}], got {k}")
    perm = np.random.default_rng(seed).permutation(m)
    return [np.sort(f) for f in np.array_split(perm, k)]


def kfold_residuals(model: Kriging, k: int = 5, seed: int = 0, refit: bool = False):
    """k-fold cross-validation residuals ``y_I - yhat_(-I)`` of a fitted model.

    Parameters
    ----------
    k : int
        Number of folds (``k = m`` is leave-one-out).
    seed : int
        Seed of the fold assignment.
    refit : bool
        False (default): closed form with the model's ``theta`` and nugget (block formula,
        no refits).  True: a fresh model with the same parameters is fitted (including the
        likelihood search) on each training part and predicts its held-out fold.

    Returns
    -------
    residuals : ndarray (m, p) (or (m,)), output units
    """
    _check_model(model)
    m, p = model.Y_.shape
    folds = fold_indices(m, k, seed)
    res = np.empty((m, p))
    if refit:
        X = model.S_ * model.X_std_ + model.X_mean_
        Y = model.Y_ * model.Y_std_ + model.Y_mean_
        for f in folds:
            train = np.setdiff1d(np.arange(m), f)
            sub = Kriging(**model.get_params()).fit(X[train], Y[train])
            res[f] = Y[f] - np.asarray(sub.predict(X[f])).reshape(len(f), p)
        return _shape_out(model, res)
    if model.gamma_ is None:
        raise ValueError("closed-form k-fold needs a global solve; this model was fitted with "
                         "method='local' (use loo_residuals or refit=True)")
    model._ensure_factors()
    with blas_single_thread():
        for g, st in zip(model.groups_, model.states_):
            for f, Pff in _P_blocks(st, folds):
                res[np.ix_(f, g)] = np.linalg.solve(Pff, st.gamma[f])
    res[:, :] *= model.Y_std_
    return _shape_out(model, res)


def error_stats(residuals) -> dict:
    """Statistics of the per-point error norm (the paper's "comprehensive error").

    For (m, p) residuals the per-point error is the Euclidean norm of each row.  Returns
    max, min, mean, std (N - 1, as the paper's tables) and rmse of that norm.
    """
    r = np.asarray(residuals, float)
    e = np.abs(r) if r.ndim == 1 else np.sqrt(np.sum(r * r, axis=1))
    return {"max": float(e.max()), "min": float(e.min()), "mean": float(e.mean()),
            "std": float(e.std(ddof=1)) if e.size > 1 else 0.0,
            "rmse": float(np.sqrt(np.mean(e * e)))}
