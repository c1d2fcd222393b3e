"""Local kriging over neighbourhoods of the sites: prediction (and a fit) at large m.

The exact predictor costs O(m) correlations per point, and every point needs the whole
m-vector ``gamma``: with m = 9,529 sites that is ~10^4 exponentials per point, far from the
10^5 points/s a compensation run needs.  Splitting ``r(x)^T gamma`` into near and far sites
does not work for the broad correlations measured errors have: ``gamma`` alternates in sign
with large entries that cancel over the whole set (the far part is as large as the result).

So the fast predictor is *local universal kriging*: the correlation parameters, nugget,
process variance and trend coefficients are the global model's; what is local is the data
each prediction uses.

* ``centres``: every ``cell_size``-th site, chosen by farthest-point sampling in the scaled
  metric (:func:`metric_scale`), so they cover the sites evenly;
* each centre's neighbourhood: its ``n_neighbors`` nearest sites, with weights
  ``alpha_c = (R_NN + eps I)^-1 (v_N - F_N beta)`` computed once;
* a point is predicted by the model of its nearest centre, blended with every centre whose
  distance is within ``delta`` of the nearest's: weight ``(1 - (d_c - d_1) / delta)^2``.  The
  weights are continuous in ``x`` (a centre enters with weight 0), so the prediction is
  continuous: a fixed-point iteration on it (compensation) converges as on the exact one.

What the local models fit (``v``, ``eps``):

* with a global solve (``gamma`` of an 'exact' or 'subset' fit) they *interpolate the exact
  predictor*: its values at the sites are known without any correlation,
  ``f(s_i) beta + (R gamma)_i = y_i - eta gamma_i``, so ``v = y - eta gamma`` and ``eps =
  eta / 100`` (:data:`DENOISED_NUGGET`, a regulariser: these values carry no noise).  The local
  model then only has to reproduce the far sites' influence between its own sites, not
  re-derive the smoothing from noisy data: on a 9,529-site expg model this halved the RMS
  difference from the exact predictor at the same neighbourhood size (``kriging/README.md``);
* without one (a 'local' fit) they smooth the data, ``v = y``, ``eps = eta``, as the exact
  predictor would on the neighbourhood alone.

Correlations of the ``exp(-sum theta_k |d_k|^p)`` family (gauss, exp, expg) are evaluated
in float32 (3x the float64 rate) when the rounding they add, ~``2^-24 |alpha_c|_2``, is
below ``tol`` (:meth:`LocalPredictor.build`): each neighbourhood's coordinates are stored
relative to its centre, scaled so that the exponent is ``sum |d_k'|^p``, and the products
with ``alpha`` are summed in float64.

Deep inside a centre's cell one neighbourhood is used: ~``n_neighbors`` correlations a point.
The MSE is local universal kriging's (eq. 10 on the neighbourhood, data with the model's
nugget): at least the exact one's, as conditioning on fewer sites can only raise the
variance.  Accuracy against the exact predictor is measured in ``benchmarks/bench_kriging.py``
and described in ``kriging/README.md``.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.linalg import cho_solve, solve_triangular
from scipy.spatial import cKDTree

from .crosscorr import CrossCorrelation, blas_single_thread
from .errors import SingularMatrixError

__all__ = ["LocalPredictor", "farthest_points", "metric_scale", "CELL_SIZE", "N_NEIGHBORS",
           "DENOISED_NUGGET"]

#: Sites per centre (the mean number of sites whose nearest centre it is).
CELL_SIZE = 32
#: Sites in each centre's neighbourhood.
N_NEIGHBORS = 256
#: Blend width as a fraction of the median distance between neighbouring centres (9,529-site
#: model, 384 neighbours: 0.1 -> 0.05 -> 0.02 took the models evaluated per point from 1.35
#: to 1.16 to 1.06, the difference from the exact predictor unchanged to 1 %; the blend only
#: has to make the prediction continuous).
BLEND = 0.02
#: Centres queried per point (all within ``delta`` of the nearest are blended).
_QUERY = 4
#: Threads of the centre look-up (cKDTree's own, GIL released).
_QUERY_WORKERS = 2
#: Regularising nugget of local models that interpolate the exact predictor's values, as a
#: fraction of the model's nugget (measured on a 9,529-site expg model, 256 neighbours:
#: RMS difference from the exact predictor 0.34 / 0.29 / 0.28 / 0.28 noise SD at 1, 0.1,
#: 0.01, 0.001 of eta; the weights' norm grows ~1.6x a decade, which float32 pays for).
DENOISED_NUGGET = 0.01
#: Smallest regularising nugget, per site of the neighbourhood: cond(R_NN + eps I) <= 1 + L / eps
#: stays below 1e10 (the exact model's own bound).
_EPS_PER_SITE = 1e-10
#: Unit roundoff of float32.
_EPS32 = 2.0 ** -24
#: Elements of the (n, rows, L) float32 work array of one block (512 KiB, within a core's L2).
_BLOCK32 = 1 << 17
#: Correlations evaluated in float32 when safe: u = sum |d_k'|^power on scaled coordinates.
_EXP_FAMILY = ("gauss", "exp", "expg")


def metric_scale(corr: str, theta: np.ndarray | None, n: int) -> np.ndarray:
    """Per-input factors that make Euclidean distance follow the correlation's decay.

    ``corr(theta, d)`` falls with ``theta_k |d_k|^p`` (p = 2 gauss, the exponent for expg,
    1 for exp and the compact-support models), so ``theta_k^(1/p)`` scales input k.  Without
    ``theta`` (the first pass) every input counts alike.
    """
    if theta is None:
        return np.ones(n)
    theta = np.asarray(theta, dtype=float)
    p = {"gauss": 2.0, "expg": float(theta[n]) if theta.size > n else 2.0}.get(corr, 1.0)
    w = theta[:n] ** (1.0 / p)
    top = w.max()
    # an input switched off (theta ~ 0) still breaks ties, it never dominates
    return np.maximum(w / top, 1e-3) if top > 0 else np.ones(n)


def farthest_points(Z: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """Indices of ``k`` rows of ``Z`` chosen greedily, each farthest from those before
    (the first at random, seeded): an even cover of the rows."""
    m = Z.shape[0]
    k = int(min(k, m))
    out = np.empty(k, dtype=np.int64)
    out[0] = int(np.random.default_rng(seed).integers(m))
    d = np.sum((Z - Z[out[0]]) ** 2, axis=1)
    for i in range(1, k):
        j = int(np.argmax(d))
        out[i] = j
        np.minimum(d, np.sum((Z - Z[j]) ** 2, axis=1), out=d)
    return out


def _exp_family(corr: str, theta: np.ndarray, n: int):
    """``(w, power)`` with ``corr(theta, d) = exp(-sum_k |w_k d_k|^power)`` for the
    exponential family (gauss, exp, expg), else None."""
    theta = np.asarray(theta, dtype=float)
    if corr == "gauss":
        return np.sqrt(theta[:n]), 2.0
    if corr == "exp":
        return theta[:n].copy(), 1.0
    if corr == "expg":
        power = float(theta[n])
        return theta[:n] ** (1.0 / power), power
    return None


class LocalPredictor:
    """Local universal kriging with the global model's parameters (see the module docstring).

    Built with :meth:`build`; arrays are in DACE's normalised space.

    Attributes
    ----------
    scale : (n,) metric factors applied to the sites to find centres and neighbours
    centres : (nc,) site indices of the centres
    neighbors : (nc, L) site indices of each centre's neighbourhood
    alpha : (nc, L, p) local weights ``(R_NN + eps I)^-1 (v_N - F_N beta)``
    delta : float, blend width (scaled distance)
    denoised : bool, whether the local models interpolate the exact predictor (``v = y -
        eta gamma``; their closed-form leave-one-out residuals are then not the data's)
    single : bool, whether prediction evaluates the correlations in float32
    """

    def __init__(self, corr, theta, eta, S, scale, centres, neighbors, alpha, delta,
                 denoised: bool = False, single: bool = False):
        self.corr, self.theta, self.eta = corr, np.asarray(theta, float), float(eta)
        self.S = S
        self.scale = np.asarray(scale, float)
        self.centres = np.asarray(centres, np.int64)
        self.neighbors = np.asarray(neighbors, np.int64)
        self.alpha = np.asarray(alpha, float)
        self.delta = float(delta)
        self.denoised = bool(denoised)
        family = _exp_family(corr, self.theta, S.shape[1])
        self.single = bool(single) and family is not None
        self._tree = cKDTree(S[self.centres] * self.scale)
        if self.single:
            self._w, self._power = family
            # each neighbourhood relative to its centre (small numbers: float32 keeps ~1e-8 of
            # the differences), scaled so that the exponent is sum |d'|^power
            B = (S[self.neighbors] - S[self.centres][:, None, :]) * self._w
            self._b32 = np.ascontiguousarray(B.transpose(0, 2, 1), dtype=np.float32)  # (nc, n, L)

    # ------------------------------------------------------------------------------ build
    @classmethod
    def build(cls, corr, theta, eta, S, F, Y, beta, scale, n_neighbors: int = N_NEIGHBORS,
              cell_size: int = CELL_SIZE, gamma=None, tol=None) -> "LocalPredictor":
        """Centres, neighbourhoods and weights for sites ``S`` (m, n), outputs ``Y`` (m, p),
        trend ``F`` (m, q) with coefficients ``beta`` (q, p).

        ``gamma`` (m, p), the exact solve's ``R^-1 (Y - F beta)``: the local models
        interpolate the exact predictor (module docstring); None: they smooth ``Y``.
        ``tol`` (p,): largest float32 rounding error allowed per output (normalised units);
        None: float64 throughout.
        """
        m = S.shape[0]
        Z = S * scale
        L = int(min(n_neighbors, m))
        nc = max(1, int(np.ceil(m / cell_size)))
        centres = farthest_points(Z, nc)
        _, nbr = cKDTree(Z).query(Z[centres], L)
        nbr = np.sort(nbr.reshape(len(centres), L), axis=1)
        if gamma is not None:
            values = Y - eta * gamma            # the exact predictor at the sites
            eps = max(DENOISED_NUGGET * eta, min(eta, _EPS_PER_SITE * L))
        else:
            values, eps = Y, eta
        resid = values - F @ beta
        alpha = np.empty((len(centres), L, Y.shape[1]))

        def weights(c):
            idx = nbr[c]
            C = cls._factor(corr, theta, eps, S[idx])
            alpha[c] = cho_solve((C, True), resid[idx], check_finite=False)

        with blas_single_thread(), ThreadPoolExecutor(max_workers=2) as ex:
            list(ex.map(weights, range(len(centres))))
        if len(centres) > 1:
            dc, _ = cKDTree(Z[centres]).query(Z[centres], 2)
            delta = BLEND * float(np.median(dc[:, 1]))
        else:
            delta = 1.0
        single = tol is not None and bool(np.all(cls.rounding32(alpha) <= np.asarray(tol)))
        return cls(corr, theta, eta, S, scale, centres, nbr, alpha, delta,
                   denoised=gamma is not None, single=single)

    @staticmethod
    def rounding32(alpha) -> np.ndarray:
        """Estimated error (per output, normalised) of float32 correlations with weights
        ``alpha`` (nc, L, p): ``2^-24`` times the largest ``|alpha_c|_2`` (independent
        roundings of the L correlations; about twice the RMS error measured)."""
        return _EPS32 * np.sqrt(np.max(np.sum(alpha * alpha, axis=1), axis=0))

    @staticmethod
    def _factor(corr, theta, eta, P):
        R = CrossCorrelation(corr, theta, P)(P)
        R[np.diag_indices_from(R)] += eta
        try:
            return np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            raise SingularMatrixError(f"a local neighbourhood's correlation matrix is singular "
                                      f"for corr={corr!r}; use a nugget") from None

    # ----------------------------------------------------------------------------- assign
    def assign(self, Sx):
        """Blend weights: arrays ``(point, centre, weight)`` over every (point, centre) pair
        used, weights summing to 1 per point."""
        k = Sx.shape[0]
        nq = min(_QUERY, len(self.centres))
        d, c = self._tree.query(Sx * self.scale, nq, workers=_QUERY_WORKERS)
        d = d.reshape(k, nq)
        c = c.reshape(k, nq)
        t = (d - d[:, :1]) / self.delta
        w = np.where(t < 1.0, (1.0 - np.minimum(t, 1.0)) ** 2, 0.0)
        w /= w.sum(axis=1, keepdims=True)
        keep = w > 0.0
        pts = np.broadcast_to(np.arange(k)[:, None], (k, nq))[keep]
        return pts, c[keep], w[keep]

    def _cross(self, c):
        # built per use: cheap, and it holds per-thread work arrays that must not pile up
        return CrossCorrelation(self.corr, self.theta, self.S[self.neighbors[c]])

    def _by_centre(self, Sx, func, width, n_jobs):
        """Sum over the centres used by the points ``Sx`` of ``w * func(c, points)`` (the
        centres split between ``n_jobs`` threads, each with its own sum)."""
        pts, cen, w = self.assign(Sx)
        order = np.argsort(cen, kind="stable")
        pts, cen, w = pts[order], cen[order], w[order]
        cut = np.flatnonzero(np.diff(cen)) + 1
        groups = list(zip(np.split(pts, cut), np.split(w, cut), cen[np.r_[0, cut]])) if len(cen) else []

        def run(part):
            out = np.zeros((Sx.shape[0], width))
            for p_, w_, c in part:
                out[p_] += w_[:, None] * func(int(c), p_)  # a point occurs once per centre
            return out

        if n_jobs > 1 and len(groups) > 1:
            parts = [groups[i::n_jobs] for i in range(n_jobs)]
            with blas_single_thread(), ThreadPoolExecutor(max_workers=n_jobs) as ex:
                return sum(ex.map(run, parts))
        return run(groups)

    def correction(self, Sx, n_jobs: int = 2) -> np.ndarray:
        """``sum_c w_c r_c(x)^T alpha_c`` at the (normalised) points ``Sx``: the prediction
        minus the trend ``f(x) beta``, shape (k, p)."""
        if self.single:
            return self._by_centre(Sx, lambda c, p_: self._correction32(c, Sx[p_]),
                                   self.alpha.shape[2], n_jobs)
        return self._by_centre(Sx, lambda c, p_: self._cross(c)(Sx[p_]) @ self.alpha[c],
                               self.alpha.shape[2], n_jobs)

    def _correction32(self, c, P):
        """``r_c(P)^T alpha_c`` with the correlations in float32 (module docstring)."""
        B = self._b32[c]                                   # (n, L)
        n, L = B.shape
        A = ((P - self.S[self.centres[c]]) * self._w).astype(np.float32).T[:, :, None]
        k = A.shape[1]
        out = np.empty((k, self.alpha.shape[2]))
        rows = max(1, min(k, _BLOCK32 // (n * L)))
        D = np.empty((n, rows, L), dtype=np.float32)
        u = np.empty((rows, L), dtype=np.float32)
        power = np.float32(self._power)
        for a in range(0, k, rows):
            b = min(k, a + rows)
            Dv, uv = D[:, :b - a], u[:b - a]
            np.subtract(A[:, a:b], B[:, None, :], out=Dv)
            if self._power == 2.0:
                np.square(Dv, out=Dv)
            else:
                np.abs(Dv, out=Dv)
                if self._power != 1.0:
                    with np.errstate(divide="ignore"):
                        np.log(Dv, out=Dv)     # |d|^p = exp(p log|d|), 0 at d = 0
                    Dv *= power
                    np.exp(Dv, out=Dv)
            np.add.reduce(Dv, axis=0, out=uv)
            np.negative(uv, out=uv)
            np.exp(uv, out=uv)
            np.matmul(uv, self.alpha[c], out=out[a:b])     # summed in float64
        return out

    def mse(self, Sx, fx, F, sigma2, n_jobs: int = 2) -> np.ndarray:
        """Normalised MSE (eq. 10 on each neighbourhood, blended), shape (k, p):
        ``sigma2 (1 + u^T u - r^T R_NN^-1 r)`` with ``fx`` the trend rows of the points."""
        def one(c, p_):
            idx = self.neighbors[c]
            C = self._factor(self.corr, self.theta, self.eta, self.S[idx])
            Ft = solve_triangular(C, F[idx], lower=True, check_finite=False)
            _, G = np.linalg.qr(Ft)
            rt = solve_triangular(C, self._cross(c)(Sx[p_]).T, lower=True, check_finite=False)
            u = solve_triangular(G, Ft.T @ rt - fx[p_].T, trans="T", lower=False, check_finite=False)
            v = np.maximum(1.0 + np.sum(u * u, axis=0) - np.sum(rt * rt, axis=0), 0.0)
            return v[:, None] * sigma2[None, :]

        return self._by_centre(Sx, one, len(sigma2), n_jobs)

    def loo(self, Y, F, beta) -> np.ndarray:
        """Leave-one-out residuals (normalised) of the local predictor at its own sites:
        each site left out of its nearest centre's neighbourhood (closed form, ``beta``
        fixed), or predicted from it when the neighbourhood does not contain it.  Only for
        local models of the data (not ``denoised``: those have the exact model's)."""
        if self.denoised:
            raise ValueError("the local models interpolate the exact predictor: use the exact "
                             "model's leave-one-out residuals")
        m = self.S.shape[0]
        res = np.empty((m, Y.shape[1]))
        _, near = self._tree.query(self.S * self.scale)
        near = np.asarray(near).reshape(m)
        resid = Y - F @ beta
        with blas_single_thread():
            for c in np.unique(near):
                members = np.flatnonzero(near == c)
                idx = self.neighbors[c]
                pos = np.searchsorted(idx, members)
                pos = np.minimum(pos, len(idx) - 1)
                inside = idx[pos] == members
                if inside.any():
                    C = self._factor(self.corr, self.theta, self.eta, self.S[idx])
                    Ci = solve_triangular(C, np.eye(len(idx))[:, pos[inside]], lower=True,
                                          check_finite=False)
                    dinv = np.sum(Ci * Ci, axis=0)           # (R_NN^-1)_ii
                    res[members[inside]] = self.alpha[c][pos[inside]] / dinv[:, None]
                out = members[~inside]
                if len(out):
                    r = self._cross(c)(self.S[out])
                    res[out] = resid[out] - r @ self.alpha[c]
        return res
