"""Generalised least squares and the concentrated likelihood (paper eqs. 13-15).

All quantities are in DACE's normalised space: inputs ``S`` and outputs ``Y`` scaled to zero
mean and unit sample standard deviation, regression matrix ``F`` evaluated there.

For a correlation parameter ``theta`` and a relative nugget ``eta`` the covariance of the
``p`` outputs is ``sigma2_l * (R(theta) + eta I)``, ``l = 1..p``, each output with its own
process variance but all sharing ``theta`` and ``eta`` (DACE's multi-output convention).
With ``Rt = R + eta I`` and its Cholesky factor ``C`` (``Rt = C C^T``):

* ``Ft = C^-1 F``, ``Ft = Q G`` (economic QR), ``beta = G^-1 Q^T C^-1 Y`` (GLS, eq. 13),
* ``rho = C^-1 Y - Ft beta``, ``sigma2_l = |rho_l|^2 / m`` (eq. 14),
* ``gamma = C^-T rho = Rt^-1 (Y - F beta)``.

The objective minimised is the negative concentrated log-likelihood (eq. 15) of all outputs,
scaled by ``2 / (m p)``::

    psi(theta, eta) = ln|Rt| / m + (1/p) sum_l ln sigma2_l

For ``p = 1`` this is exactly ``ln`` of DACE's objective ``|R|^(1/m) sigma2``, so the optimum
is DACE's.  For ``p > 1`` DACE minimises ``|R|^(1/m) sum_l sigma2_l`` (as if all normalised
outputs shared one variance); ``psi`` is the proper joint likelihood when each output has its
own variance.  Its gradient (envelope theorem, ``beta`` being optimal) is::

    d psi / d phi = (1/m) sum_ij W_ij dRt_ij/d phi,
    W = Rt^-1 - sum_l gamma_l gamma_l^T / (p sigma2_l)

computed with one Cholesky and one ``potri`` (inverse from the factor) per evaluation; each
``dR/dtheta_k`` is an elementwise array over the m(m-1)/2 site pairs, ``dRt/deta = I``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
from scipy.linalg import blas, lapack, solve_triangular

from .correlation import _eval, _value_and_contractor
from .errors import SingularMatrixError
from .lapack import potrf_lower, potri_lower

__all__ = ["GLSState", "Likelihood", "DEFAULT_NUGGET", "gls_state", "gls_solve", "correlation_matrix",
           "mean_log", "ExactObjective"]

EPS = np.finfo(float).eps


def DEFAULT_NUGGET(m: int) -> float:
    """DACE's diagonal regularisation ``(10 + m) * eps``."""
    return (10.0 + m) * EPS


@dataclass
class GLSState:
    """Everything the predictor needs at one ``(theta, eta)`` (normalised space)."""

    theta: np.ndarray
    eta: float
    C: np.ndarray        # (m, m) lower Cholesky factor of R + eta I
    Ft: np.ndarray       # (m, q) C^-1 F
    G: np.ndarray        # (q, q) upper-triangular QR factor of Ft
    beta: np.ndarray     # (q, p)
    gamma: np.ndarray    # (m, p) (R + eta I)^-1 (Y - F beta)
    sigma2: np.ndarray   # (p,) normalised process variances
    logdet: float        # ln |R + eta I|
    objective: float     # psi
    anorm: float = float("nan")  # 1-norm of R + eta I (for the condition estimate)
    #: callable giving ``anorm`` on demand (two passes over the pairs, which most states
    #: of a search never need); dropped once used
    anorm_func: object = None

    def rcond(self) -> float:
        """LAPACK estimate of the reciprocal 1-norm condition number of R + eta I."""
        if self.anorm_func is not None:
            if not np.isfinite(self.anorm):
                self.anorm = float(self.anorm_func())
            self.anorm_func = None
        anorm = self.anorm
        if not np.isfinite(anorm):
            anorm = float(np.max(np.sum(np.abs(self.C @ self.C.T), axis=0)))
        rc, info = lapack.dpocon(self.C, anorm, uplo="L")
        return float(rc) if info == 0 else float("nan")


def _active(sigma2):
    # outputs reproduced exactly by the trend (sigma2 == 0) carry no information on theta
    return sigma2 > 1e-300


def mean_log(sigma2) -> float:
    """``(1/p) sum_l ln sigma2_l`` over the outputs not reproduced exactly by the trend."""
    a = _active(sigma2)
    return float(np.sum(np.log(sigma2[a])) / sigma2.size) if a.any() else 0.0


def gls_state(A, F, Y, theta, eta, corr, anorm_func=None, fcond=None) -> GLSState:
    """GLS fit (paper eqs. 13-14) given ``A``, the lower triangle of ``R + eta I`` (F order).

    ``A`` is overwritten by its Cholesky factor.  ``fcond`` is a list caching cond(F) (only
    computed to tell an ill-conditioned trend from an ill-conditioned ``C^-1 F``).
    Raises :class:`SingularMatrixError` if ``A`` is not positive definite.
    """
    theta = np.asarray(theta, dtype=float)
    C, info = potrf_lower(A)
    if info != 0:
        raise SingularMatrixError(
            f"correlation matrix R is not positive definite (Cholesky failed at column "
            f"{info}) for corr={corr!r}, theta={np.array2string(theta, precision=4)}, "
            f"nugget={eta:.3g}; use a nugget or larger theta")
    m = C.shape[0]
    Ft = solve_triangular(C, F, lower=True, check_finite=False)
    Q, G = np.linalg.qr(Ft)
    dg = np.abs(np.diag(G))
    if dg.min() <= 1e-10 * dg.max() or 1.0 / np.linalg.cond(G) < 1e-10:
        fcond = [] if fcond is None else fcond
        if not fcond:
            fcond.append(np.linalg.cond(F))
        if fcond[0] > 1e15:
            raise ValueError("regression matrix F is too ill conditioned: poor combination "
                             "of regression model / trend columns and design sites")
        raise SingularMatrixError(
            f"C^-1 F is too ill conditioned for corr={corr!r}, "
            f"theta={np.array2string(theta, precision=4)}")
    Yt = solve_triangular(C, Y, lower=True, check_finite=False)
    beta = np.linalg.solve(G, Q.T @ Yt)
    rho = Yt - Ft @ beta
    sigma2 = np.sum(rho * rho, axis=0) / m
    logdet = 2.0 * np.sum(np.log(np.diag(C)))
    gamma = solve_triangular(C, rho, lower=True, trans="T", check_finite=False)
    obj = logdet / m + mean_log(sigma2)
    return GLSState(theta=theta.copy(), eta=float(eta), C=C, Ft=Ft, G=G, beta=beta,
                    gamma=gamma, sigma2=sigma2, logdet=logdet, objective=obj, anorm_func=anorm_func)


#: Columns per block when the full correlation matrix is built without pair arrays.
_SOLVE_BLOCK = 512


def correlation_matrix(corr, theta, S, eta):
    """Lower triangle of ``R(theta) + eta I`` (F order; above the diagonal blocks unset) and
    its 1-norm, built in column blocks with :class:`~kriging.crosscorr.CrossCorrelation`:
    m^2 memory once, no O(m^2 n) pair arrays."""
    from .crosscorr import CrossCorrelation

    m = S.shape[0]
    A = np.empty((m, m), order="F")
    colsum = np.zeros(m)
    for a in range(0, m, _SOLVE_BLOCK):
        b = min(m, a + _SOLVE_BLOCK)
        r = CrossCorrelation(corr, theta, S[a:b])(S[a:])   # rows a.., columns a..b
        A[a:, a:b] = r
        np.abs(r, out=r)
        colsum[a:b] += r.sum(axis=0)
        colsum[b:] += r[b - a:].sum(axis=1)          # the same entries above the diagonal
    A[np.diag_indices(m)] = 1.0 + eta
    return A, float(colsum.max() + eta)


def gls_solve(S, Y, F, corr, theta, eta) -> GLSState:
    """The exact GLS state on all sites at given ``(theta, eta)`` (one Cholesky factorisation).

    The same state as :meth:`Likelihood.factor`, with the m x m matrix as the only O(m^2)
    memory (used once the likelihood search ran on a subset).
    """
    A, anorm = correlation_matrix(corr, theta, S, eta)
    st = gls_state(A, F, Y, theta, eta, corr)
    st.anorm = anorm
    return st


class ExactObjective:
    """``value(theta, eta)``: the exact objective ``psi`` on all sites ``S`` (``inf`` where R
    is singular), as :func:`gls_solve` computes it.

    ``R(theta)`` is kept for the last ``theta`` and for the best one so far (at most two m x m
    matrices): a nugget re-screen (:func:`kriging.optimize.rescreen`) tries several ``eta`` at
    one ``theta`` and then other expg exponents, building R costs about twice its Cholesky
    factorisation (m = 2,000; expg ~4x), and :meth:`solve` at the winner reuses its R."""

    def __init__(self, S, Y, F, corr):
        self.S, self.Y, self.F, self.corr = S, Y, F, corr
        self._kept: dict = {}                    # key -> (R, 1-norm), the best's and the last's
        self._best = (np.inf, None)

    def _matrix(self, key, theta, eta):
        if key not in self._kept:
            self._kept = {k: v for k, v in self._kept.items() if k == self._best[1]}
            self._kept[key] = correlation_matrix(self.corr, theta, self.S, 0.0)
        A = self._kept[key][0].copy(order="F")
        A[np.diag_indices(A.shape[0])] = 1.0 + eta
        return A

    def __call__(self, theta, eta) -> float:
        theta = np.asarray(theta, dtype=float)
        key = theta.tobytes()
        try:
            f = gls_state(self._matrix(key, theta, eta), self.F, self.Y, theta, eta, self.corr).objective
        except SingularMatrixError:
            f = np.inf
        if f < self._best[0]:
            self._best = (f, key)
        return f

    def solve(self, theta, eta) -> GLSState:
        """The state of :func:`gls_solve` at ``(theta, eta)`` (the kept R's are dropped)."""
        theta = np.asarray(theta, dtype=float)
        key = theta.tobytes()
        if key not in self._kept:
            self._kept = {}
            return gls_solve(self.S, self.Y, self.F, self.corr, theta, eta)
        st = gls_state(self._matrix(key, theta, eta), self.F, self.Y, theta, eta, self.corr)
        st.anorm = self._kept[key][1] + eta
        self._kept = {}
        return st


class Likelihood:
    """Concentrated likelihood of one group of outputs sharing ``theta``.

    Parameters
    ----------
    S : (m, n) normalised sites.
    Y : (m, p) normalised outputs.
    F : (m, q) regression matrix.
    corr : correlation model name.
    pairs : Likelihood or None
        Another likelihood on the same ``S`` and ``corr`` (e.g. of another output), whose
        site-pair arrays are shared instead of computed again.
    """

    _PAIR_ATTRS = ("_li", "_lj", "_fidx", "_diag", "absd", "_sqd", "_absdT", "_logd", "_logd0")

    def __init__(self, S: np.ndarray, Y: np.ndarray, F: np.ndarray, corr: str,
                 pairs: "Likelihood | None" = None):
        self.S = S
        self.Y = Y
        self.F = F
        self.corr = corr
        m, n = S.shape
        self.m, self.n, self.p = m, n, Y.shape[1]
        if pairs is not None and pairs.S is S and pairs.corr == corr:
            for a in self._PAIR_ATTRS:
                setattr(self, a, getattr(pairs, a))
        else:
            li, lj = np.tril_indices(m, -1)
            self._li, self._lj = li, lj
            # Fortran-order flat index of the strictly lower triangle (i > j): j * m + i
            self._fidx = lj * m + li
            self._diag = np.arange(m) * (m + 1)
            self.absd = np.abs(S[li] - S[lj])
            self._sqd = self.absd * self.absd if corr == "gauss" else None
            self._absdT = (np.ascontiguousarray(self.absd.T)
                           if corr in ("lin", "spherical", "cubic", "spline") else None)
            if corr == "expg":
                with np.errstate(divide="ignore"):
                    self._logd = np.log(self.absd)
                self._logd0 = np.where(self.absd > 0.0, self._logd, 0.0)
            else:
                self._logd = self._logd0 = None
        self.n_evals = 0
        self._last = None
        self._lock = threading.Lock()
        self._Fcond = None
        self._scratch = threading.local()

    def _work(self):
        """``work(name, shape, order='C')``: scratch arrays of this thread, reused from one
        evaluation to the next (a search may run two starts on one likelihood in two
        threads, so each thread has its own)."""
        store = getattr(self._scratch, "arrays", None)
        if store is None:
            store = self._scratch.arrays = {}

        def work(name, shape, order="C"):
            a = store.get(name)
            if a is None or a.shape != shape or not (a.flags.f_contiguous if order == "F"
                                                      else a.flags.c_contiguous):
                a = store[name] = np.empty(shape, order=order)
            return a

        return work

    def release(self) -> None:
        """Free the scratch arrays of every thread (O(m^2 n)) and the last evaluation's
        state, once a search is over (a caller keeps the states it needs)."""
        self._scratch = threading.local()
        self._last = None

    # ----------------------------------------------------------------------------------
    def corr_pairs(self, theta, want_jac=False):
        """Correlations of all site pairs (i > j, row-major lower triangle) and Jacobian."""
        return _eval(self.corr, theta, self.absd, want_jac, sqd=self._sqd, logd=self._logd,
                     absdT=self._absdT)

    def _matrix(self, r, eta):
        m = self.m
        buf = np.empty(m * m)  # upper triangle left unset: dpotrf('L') never reads it
        buf[self._fidx] = r
        buf[self._diag] = 1.0 + eta
        return buf.reshape((m, m), order="F")

    def factor(self, theta, eta, r=None) -> GLSState:
        """GLS fit at ``(theta, eta)``; raises :class:`SingularMatrixError` if impossible."""
        theta = np.asarray(theta, dtype=float)
        if r is None:
            r, _ = self.corr_pairs(theta)
        A = self._matrix(r, eta)
        li, lj, m = self._li, self._lj, self.m      # not self: a kept state must not keep
                                                    # this likelihood (and its scratch) alive

        def anorm():
            ar = np.abs(r)
            colsum = np.bincount(li, weights=ar, minlength=m) + np.bincount(lj, weights=ar, minlength=m)
            return colsum.max() + 1.0 + eta

        if self._Fcond is None:
            self._Fcond = []
        return gls_state(A, self.F, self.Y, theta, eta, self.corr, anorm, self._Fcond)

    @staticmethod
    def _active(sigma2):
        return _active(sigma2)

    # ----------------------------------------------------------------------------------
    def value(self, theta, eta) -> float:
        """Objective ``psi`` (``inf`` where R is singular)."""
        with self._lock:
            self.n_evals += 1
        try:
            return self.factor(theta, eta).objective
        except SingularMatrixError:
            return np.inf

    def value_and_grad(self, theta, eta):
        """``psi`` and its gradient with respect to ``theta`` (raw) and ``eta``.

        Raises :class:`SingularMatrixError` where R is singular.
        """
        with self._lock:
            self.n_evals += 1
        theta = np.asarray(theta, dtype=float)
        work = self._work()
        r, contract = _value_and_contractor(self.corr, theta, self.absd, self._sqd, self._logd,
                                            self._logd0, self._absdT, work=work)
        st = self.factor(theta, eta, r=r)
        m = self.m
        # the inverse in a reused array (the state keeps its factor C)
        Rinv = work("Rinv", (m, m), order="F")
        Rinv[...] = st.C
        Rinv, info = potri_lower(Rinv)
        if info != 0:
            raise SingularMatrixError("inversion of R from its Cholesky factor failed")
        a = self._active(st.sigma2)
        s = np.where(a, 1.0 / (self.p * np.where(a, st.sigma2, 1.0)), 0.0)
        # W = Rinv - sum_l s_l gamma_l gamma_l^T (lower triangle, in place: one rank-p
        # update), needed on the strictly lower triangle and its trace
        W = blas.dsyrk(-1.0, st.gamma * np.sqrt(s), beta=1.0, c=Rinv, lower=1, overwrite_c=1)
        Wf = W.ravel(order="F")
        w = np.take(Wf, self._fidx, out=work("w", self._fidx.shape))
        g_theta = (2.0 / m) * contract(w)
        g_eta = np.sum(Wf[self._diag]) / m
        self._last = (theta.copy(), float(eta), st)
        return st.objective, g_theta, g_eta, st

    def state(self, theta, eta) -> GLSState:
        """:meth:`factor` at ``(theta, eta)``, reusing the state of the last
        :meth:`value_and_grad` when it was at exactly that point."""
        theta = np.asarray(theta, dtype=float)
        last = self._last
        if last is not None and last[1] == float(eta) and np.array_equal(last[0], theta):
            return last[2]
        return self.factor(theta, eta)
