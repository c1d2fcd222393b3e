"""The :class:`Kriging` estimator: DACE-equivalent universal kriging (paper eqs. 1-15).

Normalisation, GLS and predictor follow DACE's ``dacefit``/``predictor`` exactly:

* inputs and outputs are scaled column by column to zero mean and unit *sample* standard
  deviation (N - 1; a constant column gets scale 1); ``theta`` refers to these normalised
  inputs;
* ``R_ij = corr(theta, S_i - S_j)`` plus ``nugget`` on the diagonal (DACE: ``(10 + m) eps``),
  ``C`` its lower Cholesky factor, ``Ft = C^-1 F = Q G``, ``beta = G^-1 Q^T C^-1 Y``,
  ``gamma = R^-1 (Y - F beta)``, ``sigma2 = sY^2 |C^-1 Y - Ft beta|^2 / m``;
* prediction ``y(x) = mY + sY (f(x) beta + r(x)^T gamma)``;
  MSE (eq. 10) ``sigma2 (1 + u^T u - r^T R^-1 r)`` with ``u = G^-T (Ft^T C^-1 r - f(x))``,
  clipped at zero.

Nugget: which to use when
-------------------------
``nugget=None`` (default) is DACE's ``(10 + m) eps``: the model *interpolates* the data
(MSE ~ 0 at the sites).  Use it for noise-free data (simulations).  For measurements, e.g.
robot errors that carry +-0.06 mm repeatability and tracker noise, use
``nugget='estimate'``: the covariance becomes ``sigma2 (R + eta I)`` and the relative
nugget ``eta`` (noise variance / process variance) is estimated by maximum likelihood with
``theta``.  The model then smooths instead of fitting the noise; ``noise_variance_ =
eta * sigma2_`` estimates the noise variance, the prediction and its MSE are those of the
noise-free function (add ``noise_variance_`` for the MSE of a new *measurement*).  A float
nugget fixes ``eta``.  Duplicate sites are only allowed with ``'estimate'`` or a float
nugget > 0.

Default bounds (normalised inputs) and conditioning
---------------------------------------------------
The bounds are not cosmetic: as theta -> 0 every site becomes perfectly correlated with
every other and R tends to a low-rank matrix; for gauss, m = 500 and n = 6, cond(R) passes
1e13 before theta = 0.01, where the variance estimate and the MSE are meaningless.  The
defaults keep ``cond(R + eta I) <= MAX_COND`` (1e10):

* fixed nugget (DACE's default or a float): each ``theta_k`` in
  :data:`DEFAULT_THETA_BOUNDS`, with the lower bound raised, per data set, to the smallest
  isotropic theta whose R has cond <= MAX_COND (``theta_lower_``; a bisection with a few
  Cholesky factorisations).  For gauss and exp this bounds cond(R) for every theta above
  it: R(theta) = R(theta') o R(theta - theta') and, by Schur's product theorem, a Hadamard
  product with a correlation matrix cannot lower the smallest eigenvalue.
* ``nugget='estimate'``: ``eta >= m / MAX_COND`` gives cond(R + eta I) <= 1 + m / eta <=
  MAX_COND whatever theta, so theta's lower bound is only 1e-6 (an irrelevant input can be
  switched off, as scikit-learn's length scale running to its upper bound does).

``rcond_`` reports LAPACK's estimate of the reciprocal condition number reached; explicit
``theta_bounds`` / ``nugget_bounds`` are used as given.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.linalg import solve_triangular

from .correlation import CORRELATIONS, expand_theta
from .crosscorr import CrossCorrelation, blas_single_thread
from .errors import SingularMatrixError
from .fitting import MAX_COND, FitStages
from .likelihood import DEFAULT_NUGGET, gls_solve
from .localcheck import N_CHECK, still_valid
from .localcheck import local_check as check_local
from .regression import REGRESSIONS, evaluate_trend, get_trend, trend_name
from .scaling import METHODS, PREDICT_EXACT_MAX, PREDICTORS, resolve_method, resolve_predictor

__all__ = ["Kriging", "DEFAULT_THETA_BOUNDS", "DEFAULT_NUGGET_BOUNDS"]

#: Default (lower, upper) bounds on each theta_k, normalised inputs (unit std).  The lower
#: bound is raised further, per data set, to keep cond(R) <= MAX_COND (see Kriging).
DEFAULT_THETA_BOUNDS: dict[str, tuple[float, float]] = {
    "gauss": (1e-3, 30.0),
    "exp": (1e-3, 30.0),
    "expg": (1e-3, 30.0),
    "lin": (1e-3, 10.0),
    "spherical": (1e-3, 10.0),
    "cubic": (1e-3, 10.0),
    "spline": (1e-3, 10.0),
}
#: Default lower theta bound with nugget='estimate': the nugget's own lower bound m / MAX_COND
#: already keeps cond(R + eta I) <= 1 + m / eta <= MAX_COND, so theta may go (almost) to 0,
#: which switches an irrelevant input off.
ESTIMATE_THETA_LOWER = 1e-6
#: Default bounds on the exponent of ``expg``.
DEFAULT_EXPG_POWER_BOUNDS = (0.2, 2.0)
#: Default bounds on the estimated relative nugget eta (noise variance / process variance);
#: None means m / MAX_COND.
DEFAULT_NUGGET_BOUNDS = (None, 1.0)

#: Blocks per unit of work of a prediction thread (trend and scaling done once per unit).
_OUTER_BLOCKS = 16
def _as_2d(a, name):
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must be 2-D, got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{name} has a non-finite value at row {i}, column {j}")
    return a


def duplicate_rows(X: np.ndarray) -> list[list[int]]:
    """Groups (lists of 0-based row indices) of identical rows of ``X``."""
    order = np.lexsort(X.T[::-1])
    Xs = X[order]
    same = np.all(Xs[1:] == Xs[:-1], axis=1)
    groups, cur = [], [int(order[0])]
    for k, s in enumerate(same):
        if s:
            cur.append(int(order[k + 1]))
        else:
            if len(cur) > 1:
                groups.append(sorted(cur))
            cur = [int(order[k + 1])]
    if len(cur) > 1:
        groups.append(sorted(cur))
    return groups


class Kriging(FitStages):
    """Universal kriging with DACE's conventions and fast maximum likelihood.

    Parameters
    ----------
    corr : str
        Correlation model, one of :data:`~kriging.CORRELATIONS`.
    regr : {0, 1, 2}
        Polynomial trend (DACE ``regpoly0/1/2``) on the normalised inputs.  Default 1
        (linear, the paper's eq. 2).
    theta : array_like or None
        Correlation parameters on the normalised inputs (length n, n + 1 for ``expg`` whose
        last entry is the exponent in (0, 2]).  With ``optimize=True`` it is an extra start
        for the search; a scalar (``[theta, p]`` for ``expg``) makes the model isotropic as
        in DACE.  Required when ``optimize=False``.
    optimize : bool
        Estimate ``theta`` (and an estimated nugget) by maximum likelihood (eq. 15).
    nugget : None, float or 'estimate'
        ``None``: DACE's ``(10 + m) eps``.  Float: fixed relative nugget ``eta``.
        ``'estimate'``: ``eta`` estimated by ML.  See the module docstring for which to use.
    trend : callable, str or None
        Extra trend columns: a callable ``f(X) -> (k, q)`` of the *raw* inputs, or the name
        of one registered with :func:`kriging.register_trend` (needed to save the model).
    theta_bounds : (lo, hi) or None
        Bounds on each ``theta_k`` (scalars or length-n arrays); default
        :data:`DEFAULT_THETA_BOUNDS` [corr].
    power_bounds : (lo, hi)
        Bounds on the ``expg`` exponent.
    nugget_bounds : (lo, hi)
        Bounds on the estimated ``eta``.
    theta_per_output : bool
        Fit one ``theta`` (and nugget) per output column instead of DACE's shared one.
    optimizer : {'lbfgsb', 'boxmin'}
        L-BFGS-B with analytic gradients (default) or DACE's pattern search (reference).
    n_starts : int or None
        Number of deterministic starts refined by L-BFGS-B (run in parallel threads).
        None (default): 2 for a shared ``theta``, 1 for each output's search with
        ``theta_per_output`` (p searches in parallel already; on the reference problem the
        second start reached the same optimum for every output at ~40% more cost).
    n_jobs : int or None
        Threads for large predictions (None: 2; 1: none).
    coarse : bool
        For m >= 2 * COARSE_SIZE, run the screen and multi-start search on a fixed
        (seeded) subset of COARSE_SIZE sites, then refine with one L-BFGS-B run on each of
        the nested larger subsets (x COARSE_FACTOR, while at most m / 2) and finally on all
        sites, each from the optimum below (the result is a stationary point of the full
        likelihood either way; the levels only save full-size evaluations: a start from a
        200-site optimum cost ~50 full evaluations at m = 2,218, one from an 800-site
        optimum ~17).  Only used when the
        trend has at most COARSE_SIZE / 20 columns (a subset estimates few trend
        coefficients well; with regr=2 in 6-D, 28 columns, the subset landscape differs).
    method : {'auto', 'exact', 'subset', 'local'}
        How the fit scales with m (see :mod:`kriging.scaling`): ``'exact'`` maximises the
        likelihood on all sites (DACE's estimator, the reference); ``'subset'`` on
        ``subset_size`` random sites, then solves exactly on all sites (one Cholesky
        factorisation, m^2 memory, no pair arrays); ``'local'`` uses the subset's parameters
        with local kriging in neighbourhoods (no m x m matrix at all).  ``'auto'`` (default):
        exact up to :data:`kriging.scaling.EXACT_MAX` sites, subset while two m x m matrices
        fit in :data:`kriging.scaling.DENSE_MEMORY`, local beyond.
    subset_size : int or None
        Sites of the likelihood search for ``'subset'``/``'local'`` (default
        :data:`kriging.scaling.SUBSET_SIZE`).
    predictor : {'auto', 'exact', 'local'}
        ``'exact'``: the DACE predictor, O(m) per point; ``'local'``: local universal kriging
        with this model's parameters (:class:`kriging.local.LocalPredictor`, ~``n_neighbors``
        correlations per point, continuous).  ``'auto'``: exact, except beyond
        :data:`kriging.scaling.PREDICT_EXACT_MAX` sites where :meth:`local_check` finds the
        local one within :data:`kriging.scaling.LOCAL_TOLERANCE` of the exact one's own
        predictive SD (checked on first use, or when the model is saved).  A ``'local'`` fit
        always predicts locally.
    n_neighbors : int or None
        Sites per neighbourhood of the local predictor.  None (default): with
        ``predictor='auto'`` the smallest of :data:`kriging.localcheck.NEIGHBOR_SIZES` that
        passes the check, else :data:`kriging.local.N_NEIGHBORS`.
    start : (theta, nugget), list of such pairs, or None
        A warm start: one L-BFGS-B run on the search sites from the best of them (the first
        with its nugget re-screened), without the screen and the coarse levels (e.g. from
        an optimum found on a subset).  ``nugget`` is used only with ``nugget='estimate'``.
    rescreen_start : bool
        Re-screen the nugget (and the expg exponent) of ``start`` on the search sites
        before refining it (default True; see :func:`kriging.optimize.rescreen`).  False
        when the start was already re-screened at about this density of sites, as
        :func:`kriging.select` does for its finalists.

    Attributes
    ----------
    theta_ : ndarray, (n_theta,) or (p, n_theta) with ``theta_per_output``
    beta_ : ndarray (q, p)        GLS trend coefficients (normalised space, as DACE)
    gamma_ : ndarray (m, p)       ``R^-1 (Y - F beta)`` (DACE's ``gamma`` transposed)
    sigma2_ : ndarray (p,)        process variances in output units (DACE's ``sigma2``)
    nugget_ : ndarray (p,)        relative nugget used for each output
    noise_variance_ : ndarray (p,) ``nugget_ * sigma2_`` (output units squared)
    objective_ : ndarray (p,)     likelihood objective psi of each output's group
    n_evals_ : int                full-size objective evaluations of the search
    n_evals_coarse_ : int         evaluations on the coarse subset (~(200/m)^3 the cost)
    rcond_ : ndarray (p,)         reciprocal condition number estimate of R + eta I
    at_bounds_ : list[str]        parameters that ended on a search bound
    method_ : str                 the method used ('auto' resolved)
    ml_sites_ : ndarray           indices of the sites the likelihood search used
    nugget_sites_ : int           sites the nugget was last judged on: the search's, or more
                                  when the 'subset' method re-screened it
    """

    def __init__(self, corr: str = "gauss", regr: int = 1, theta=None, optimize: bool = True,
                 nugget=None, trend=None, theta_bounds=None,
                 power_bounds=DEFAULT_EXPG_POWER_BOUNDS, nugget_bounds=DEFAULT_NUGGET_BOUNDS,
                 theta_per_output: bool = False, optimizer: str = "lbfgsb",
                 n_starts: int | None = None, n_jobs: int | None = None, coarse: bool = True,
                 method: str = "auto", subset_size: int | None = None, predictor: str = "auto",
                 n_neighbors: int | None = None, start=None, rescreen_start: bool = True):
        self.corr = corr
        self.regr = regr
        self.theta = theta
        self.optimize = optimize
        self.nugget = nugget
        self.trend = trend
        self.theta_bounds = theta_bounds
        self.power_bounds = power_bounds
        self.nugget_bounds = nugget_bounds
        self.theta_per_output = theta_per_output
        self.optimizer = optimizer
        self.n_starts = n_starts
        self.n_jobs = n_jobs
        self.coarse = coarse
        self.method = method
        self.subset_size = subset_size
        self.predictor = predictor
        self.n_neighbors = n_neighbors
        self.start = start
        self.rescreen_start = rescreen_start

    # ------------------------------------------------------------------------------ params
    def get_params(self, deep: bool = True) -> dict:
        keys = ("corr", "regr", "theta", "optimize", "nugget", "trend", "theta_bounds",
                "power_bounds", "nugget_bounds", "theta_per_output", "optimizer", "n_starts",
                "n_jobs", "coarse", "method", "subset_size", "predictor", "n_neighbors", "start",
                "rescreen_start")
        return {k: getattr(self, k) for k in keys}

    def set_params(self, **params):
        for k, v in params.items():
            if k not in self.get_params():
                raise ValueError(f"unknown parameter {k!r}")
            setattr(self, k, v)
        return self

    def __repr__(self):
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items()
                         if k in ("corr", "regr", "nugget", "theta_per_output") or v is not None
                         and k in ("theta", "trend"))
        return f"Kriging({args})"

    def _check_params(self):
        if self.corr not in CORRELATIONS:
            raise ValueError(f"unknown correlation {self.corr!r}; expected one of {', '.join(CORRELATIONS)}")
        if self.regr not in REGRESSIONS:
            raise ValueError(f"regr must be 0, 1 or 2, got {self.regr!r}")
        nug = self.nugget
        if not (nug is None or nug == "estimate" or (isinstance(nug, (int, float)) and
                                                     not isinstance(nug, bool) and
                                                     np.isfinite(nug) and nug >= 0)):
            raise ValueError(f"nugget must be None, a float >= 0 or 'estimate', got {nug!r}")
        if self.n_starts is not None and not (isinstance(self.n_starts, (int, np.integer))
                                              and self.n_starts >= 1):
            raise ValueError(f"n_starts must be None or an integer >= 1, got {self.n_starts!r}")
        if self.optimizer not in ("lbfgsb", "boxmin"):
            raise ValueError(f"optimizer must be 'lbfgsb' or 'boxmin', got {self.optimizer!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.predictor not in PREDICTORS:
            raise ValueError(f"predictor must be one of {', '.join(PREDICTORS)}, got {self.predictor!r}")
        for name in ("subset_size", "n_neighbors"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, np.integer)) and v >= 2):
                raise ValueError(f"{name} must be None or an integer >= 2, got {v!r}")
        if not self.optimize:
            if self.theta is None:
                raise ValueError("optimize=False needs theta")
            if nug == "estimate":
                raise ValueError("nugget='estimate' needs optimize=True (or give a float nugget)")

    def _trend_func(self):
        t = self.trend
        if t is None:
            return None
        if isinstance(t, str):
            return get_trend(t)
        if not callable(t):
            raise TypeError("trend must be a callable, a registered trend name or None")
        return t

    @property
    def trend_name_(self) -> str | None:
        """Registered name of the trend (None without a trend; ``ValueError`` if unnamed)."""
        if self.trend is None:
            return None
        if isinstance(self.trend, str):
            return self.trend
        name = trend_name(self.trend)
        if name is None:
            raise ValueError("the trend callable is not registered, so the model cannot be saved: "
                             "register it with kriging.register_trend(name, func) and pass "
                             "trend=name (or the registered callable)")
        return name

    # --------------------------------------------------------------------------- fitting
    def _design(self, S, X, fitting=False):
        F = REGRESSIONS[self.regr](S)
        tf = self._trend_func()
        if tf is not None:
            T = evaluate_trend(tf, X)
            if fitting:
                sc = np.sqrt(np.mean(T * T, axis=0))
                sc[sc == 0] = 1.0
                self.trend_scale_ = sc
            F = np.hstack([F, T / self.trend_scale_])
        return F

    def _bounds(self, n, estimate=False):
        if self.theta_bounds is not None:
            lo, hi = self.theta_bounds
        else:
            lo, hi = DEFAULT_THETA_BOUNDS[self.corr]
            if estimate:
                lo = ESTIMATE_THETA_LOWER
        lo = np.broadcast_to(np.asarray(lo, float), (n,)).copy()
        hi = np.broadcast_to(np.asarray(hi, float), (n,)).copy()
        if np.any(lo <= 0) or np.any(hi < lo):
            raise ValueError(f"theta bounds must satisfy 0 < lo <= hi, got {lo}, {hi}")
        return lo, hi

    def fit(self, X, Y):
        """Fit the model to sites ``X`` (m, n) and observations ``Y`` (m,) or (m, p).

        Returns
        -------
        self

        Raises
        ------
        ValueError
            Bad shapes, non-finite values, duplicate sites without a nugget, too many trend
            columns.
        SingularMatrixError
            R singular at a given ``theta`` (``optimize=False``).
        FitError
            The likelihood search failed from every start.
        """
        t0 = time.perf_counter()
        self._check_params()
        X = _as_2d(X, "X")
        Yin = np.asarray(Y, dtype=float)
        self._y_1d = Yin.ndim == 1
        Y = _as_2d(Y, "Y")
        m, n = X.shape
        if Y.shape[0] != m:
            raise ValueError(f"X has {m} rows but Y has {Y.shape[0]}")
        if m < 2:
            raise ValueError("need at least 2 sites")
        p = Y.shape[1]

        allow_dup = self.nugget == "estimate" or (self.nugget is not None and self.nugget > 0)
        if not allow_dup:
            dups = duplicate_rows(X)
            if dups:
                desc = "; ".join("rows " + ", ".join(map(str, g)) for g in dups[:5])
                more = f" (and {len(dups) - 5} more groups)" if len(dups) > 5 else ""
                raise ValueError(f"duplicate sites in X (0-based): {desc}{more}; multiple design "
                                 "sites are not allowed without a nugget (use nugget='estimate')")

        mS = X.mean(axis=0)
        sS = X.std(axis=0, ddof=1)
        sS[sS == 0] = 1.0
        mY = Y.mean(axis=0)
        sY = Y.std(axis=0, ddof=1)
        sY[sY == 0] = 1.0
        S = (X - mS) / sS
        Yn = (Y - mY) / sY
        F = self._design(S, X, fitting=True)
        if F.shape[1] > m:
            raise ValueError(f"least squares problem is underdetermined: {F.shape[1]} regression "
                             f"columns for {m} sites")

        self.n_features_in_ = n
        self.n_outputs_ = p
        self.X_mean_, self.X_std_, self.Y_mean_, self.Y_std_ = mS, sS, mY, sY
        self.S_, self.Y_, self.F_ = S, Yn, F

        base_nugget = DEFAULT_NUGGET(m) if self.nugget in (None, "estimate") else float(self.nugget)
        estimate = self.nugget == "estimate"
        groups = [[j] for j in range(p)] if self.theta_per_output else [list(range(p))]
        theta_user = None
        isotropic = False
        if self.theta is not None:
            traw = np.atleast_1d(np.asarray(self.theta, float)).ravel()
            isotropic = (traw.size == 1) or (self.corr == "expg" and traw.size == 2 and n > 1)
            theta_user = expand_theta(self.corr, traw, n)

        lo, hi = self._bounds(n, estimate)
        if estimate:
            nb = self.nugget_bounds
            eb = (m / MAX_COND if nb[0] is None else float(nb[0]), float(nb[1]))
            if not (0 < eb[0] <= eb[1]):
                raise ValueError(f"nugget_bounds must satisfy 0 < lo <= hi, got {eb}")
            eb = (max(eb[0], base_nugget), max(eb[1], base_nugget))
        else:
            eb = (base_nugget, base_nugget)

        method = resolve_method(self.method, m)
        self.method_ = method
        args = (groups, n, estimate, base_nugget, theta_user, isotropic, lo, hi, eb)
        with blas_single_thread():
            if method == "exact":
                self.ml_sites_ = np.arange(m)
                self.nugget_sites_ = m
                self._fit_groups(S, Yn, F, *args)
            else:
                self._fit_large(S, Yn, F, method, *args)
        self._collect()
        self.local_ = self.local_check_ = None
        if method == "local":
            self._build_local()   # the model itself (a 'subset' model builds it on first use)
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _collect(self):
        """Public learned attributes from the per-group GLS states."""
        p = self.n_outputs_
        m = self.S_.shape[0]
        q = self.F_.shape[1]
        beta = np.empty((q, p))
        gamma = np.empty((m, p))
        s2 = np.empty(p)
        nug = np.empty(p)
        obj = np.empty(p)
        rc = np.empty(p)
        for g, st in zip(self.groups_, self.states_):
            beta[:, g] = st.beta
            if st.gamma is not None:
                gamma[:, g] = st.gamma
            s2[g] = st.sigma2
            nug[g] = st.eta
            obj[g] = st.objective
            rc[g] = st.rcond() if st.C is not None else np.nan
        self.beta_ = beta
        self.gamma_ = gamma if all(st.gamma is not None for st in self.states_) else None
        self.sigma2_ = self.Y_std_ ** 2 * s2
        self.nugget_ = nug
        self.noise_variance_ = nug * self.sigma2_
        self.objective_ = obj
        self.rcond_ = rc
        if self.theta_per_output:
            self.theta_ = np.vstack([st.theta for st in self.states_])
        else:
            self.theta_ = self.states_[0].theta.copy()

    def _check_fitted(self):
        if not hasattr(self, "states_"):
            raise ValueError("this Kriging model is not fitted yet; call fit(X, Y) first")

    # ------------------------------------------------------------------------ prediction
    def predict(self, X, return_mse: bool = False):
        """Predict at ``X`` (k, n); optionally also the MSE of eq. 10 (never negative).

        Returns ``y`` of shape (k, p) (or (k,) when fitted with 1-D ``Y``) and, with
        ``return_mse``, ``mse`` of the same shape (beyond
        :data:`kriging.scaling.PREDICT_EXACT_MAX` sites with ``predictor='auto'``: the local
        predictor's MSE, an upper bound of the exact one, which costs m^2 per point).  Works
        in blocks so that memory stays
        O(block x m x n) whatever k (see :class:`CrossCorrelation`; blocks of a few dozen
        rows for the product models, so that their work array stays in cache).
        """
        self._check_fitted()
        X = _as_2d(X, "X")
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} columns, the model was fitted with {self.n_features_in_}")
        k = X.shape[0]
        p = self.n_outputs_
        y = np.empty((k, p))
        mse = np.empty((k, p)) if return_mse else None
        if self.predictor_ == "local":
            self._predict_local(X, y, mse)
            return self._output(y, mse, return_mse)
        if self.gamma_ is None:
            raise ValueError("this model was fitted with method='local': it has no global "
                             "solve, so it predicts with the local predictor only")
        if return_mse and self.predictor == "auto" and self.S_.shape[0] > PREDICT_EXACT_MAX:
            # the exact MSE costs m^2 per point (~10^8 at m = 10^4): the local one, an upper
            # bound (conditioning on fewer sites), with the exact mean
            try:
                self._predict_local(X, np.empty_like(y), mse)
                return_mse, keep_mse = False, mse
            except SingularMatrixError:
                keep_mse = None     # no local model at this size: the exact MSE after all
        else:
            keep_mse = None
        if return_mse:
            self._ensure_factors()
        ccs = [CrossCorrelation(self.corr, st.theta, self.S_) for st in self.states_]
        step = ccs[0].block_rows()
        outer = step * _OUTER_BLOCKS
        if return_mse:
            # ~m^2 per point: even a few hundred points are shared between the threads
            outer = max(step, min(outer, -(-k // 4)))

        def block(a0):
            # trend and scaling once per outer block, correlations in cache-sized blocks
            Xc = X[a0:a0 + outer]
            Sx = (Xc - self.X_mean_) / self.X_std_
            f = self._design(Sx, Xc)
            for g, st, cc in zip(self.groups_, self.states_, ccs):
                yc = f @ st.beta
                for a, b, r in cc.blocks(Sx, step):  # r: (b - a, m)
                    yc[a:b] += r @ st.gamma
                    if return_mse:
                        rt = solve_triangular(st.C, r.T, lower=True, check_finite=False)
                        u = solve_triangular(st.G, st.Ft.T @ rt - f[a:b].T, trans="T",
                                             lower=False, check_finite=False)
                        v = 1.0 + np.sum(u * u, axis=0) - np.sum(rt * rt, axis=0)
                        mse[a0 + a:a0 + b, g] = (np.maximum(v, 0.0)[:, None]
                                                 * (st.sigma2 * self.Y_std_[g] ** 2))
                y[a0:a0 + len(Xc), g] = yc

        starts = range(0, k, outer)
        if len(starts) >= 2 and self.n_jobs != 1:
            # outer blocks in 2 threads (numpy ufuncs and LAPACK release the GIL), BLAS
            # single-threaded
            with blas_single_thread(), ThreadPoolExecutor(max_workers=self.n_jobs or 2) as ex:
                list(ex.map(block, starts))
        else:
            for a in starts:
                block(a)
        if keep_mse is not None:
            return self._output(y, keep_mse, True)
        return self._output(y, mse, return_mse)

    def _output(self, y, mse, return_mse):
        y = self.Y_mean_ + self.Y_std_ * y
        if self._y_1d:
            y = y[:, 0]
            mse = mse[:, 0] if return_mse else None
        return (y, mse) if return_mse else y

    @property
    def predictor_(self) -> str:
        """The predictor used: 'exact' or 'local' (see ``predictor``; with 'auto' beyond
        :data:`kriging.scaling.PREDICT_EXACT_MAX` sites this runs :meth:`local_check`)."""
        self._check_fitted()
        return resolve_predictor(self.predictor, getattr(self, "method_", "exact"), self.S_.shape[0],
                                 local_agrees=lambda: self.local_check()["agrees"])

    def local_check(self, n_points: int = N_CHECK) -> dict:
        """The local predictor against the exact one at ``n_points`` check points near the
        sites, and the neighbourhood size it is used with (:func:`kriging.localcheck.local_check`:
        the difference, per output, relative to the exact model's predictive SD of a new
        measurement must stay within :data:`kriging.scaling.LOCAL_TOLERANCE`).  Returns (and
        keeps as ``local_check_``, saved with the model) that function's report; ``agrees``
        is the verdict ``predictor='auto'`` follows.
        """
        self._check_fitted()
        done = getattr(self, "local_check_", None)
        if still_valid(done, self, n_points):
            return done
        if self.gamma_ is None:
            raise ValueError("a model fitted with method='local' has no exact predictor to check against")
        self.local_check_ = check_local(self, n_points)
        return self.local_check_

    def _predict_local(self, X, y, mse, rebuild: bool = True):
        """The local predictor's normalised ``y`` (and ``mse``) at ``X``, in place; with
        ``rebuild``, first (re)built at :meth:`_local_size` if it is missing or of another
        size (without, as it is: the check evaluates the size it tries)."""
        built = getattr(self, "local_", None)
        if built is None or (rebuild and built[0].neighbors.shape[1] != min(self._local_size(), self.S_.shape[0])):
            self._build_local()
        Sx = (X - self.X_mean_) / self.X_std_
        f = self._design(Sx, X)
        jobs = 1 if self.n_jobs == 1 else (self.n_jobs or 2)
        for g, st, lp in zip(self.groups_, self.states_, self.local_):
            y[:, g] = f @ st.beta + lp.correction(Sx, jobs)
            if mse is not None:
                mse[:, g] = lp.mse(Sx, f, self.F_, st.sigma2, jobs) * self.Y_std_[g] ** 2

    def drop_factors(self) -> None:
        """Free the Cholesky factors (m^2 numbers per output group) of a 'subset' or 'exact'
        model; predictions stay available, and the factors are recomputed by one exact solve
        when the MSE of the exact predictor or a cross-validation needs them."""
        self._check_fitted()
        for st in self.states_:
            st.C = st.Ft = st.G = None

    def _ensure_factors(self):
        """Recompute the Cholesky factors of a model loaded without them (large m: they are
        not stored, being one exact solve away from the stored data)."""
        if self.gamma_ is None:
            raise ValueError("this model was fitted with method='local': it has no global solve")
        for k, (g, st) in enumerate(zip(self.groups_, self.states_)):
            if st.C is None:
                with blas_single_thread():
                    self.states_[k] = gls_solve(self.S_, self.Y_[:, g], self.F_, self.corr,
                                                st.theta, st.eta)

    # ------------------------------------------------------------------------------- I/O
    def save(self, path, metadata: dict | None = None) -> None:
        """Save the fitted model (see :func:`kriging.save`)."""
        from .io import save
        save(self, path, metadata=metadata)

    @classmethod
    def load(cls, path) -> "Kriging":
        """Load a model saved with :meth:`save` (see :func:`kriging.load`)."""
        from .io import load
        return load(path)
