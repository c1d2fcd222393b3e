"""Maximum-likelihood search for the correlation parameters.

Default: bounded quasi-Newton (L-BFGS-B) on the analytic gradient of the concentrated
likelihood, in ``log theta`` (and ``log eta`` for an estimated nugget; the ``expg`` exponent
is searched directly in its bounds).  Starts are deterministic: an isotropic screen of a few
``theta`` (and nugget) values, objective only, and L-BFGS-B from the best ``n_starts`` of them.

The last refinement on many sites from a warm start (coarse levels' optimum, or a
``start``) is where the time goes: every evaluation is a full-size factorisation and
inverse.  It runs in parameters scaled by the curvature of the objective on a 500-site
subset (:func:`curvature_scale`), so that L-BFGS-B's first steps have the right length in
every parameter, and stops once an iteration gains less than :data:`FINAL_LOGLIK_TOL` in
log-likelihood.  On Series C of the UR10 set (2,218 sites) that took the expg finalist from
21 to 10 evaluations, ending at a slightly higher likelihood.

Reference: :func:`boxmin`, a port of DACE's derivative-free pattern search (``boxmin``,
``start``/``explore``/``move``) working multiplicatively on the positive parameters.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from .errors import FitError, SingularMatrixError
from .likelihood import Likelihood

#: A coarse level re-screens the nugget of the level below when it has this many times
#: its sites.
RESCREEN_RATIO = 3.0

#: Optima carried (refined) through each coarse level: the likelihood of measured data is
#: often multimodal, and a subset can rank two basins differently from the full data.
COARSE_KEEP = 2
#: Largest level (sites) on which the two best candidates are both refined even when the
#: caller keeps one: there a full evaluation is cheap, and the best candidate by its
#: starting value is not always the one that ends best (m = 500 reference problem: the
#: greedy choice switched two inputs off, held-out RMSE 0.0080 against 0.0049).
KEEP_BOTH_MAX = 1000

#: L-BFGS-B stops once an iteration gains less than this in log-likelihood: in a search
#: from the built-in starts and on coarse levels, where an early stop can leave a basin
#: half explored and change which model or start ranks first.
LOGLIK_TOL = 1e-3
#: The same for the last refinement on all sites from a warm start (the coarse levels'
#: optimum, or a user's ``start``): there every iteration costs a full-size factorisation,
#: and gains below ~0.1 in log-likelihood are far inside the parameters' uncertainty (a
#: 95 % profile interval spans 1.92).  Measured on Series C of the UR10 set (2,218 sites),
#: this tolerance alone: expg 21 -> 12 evaluations, lin 17 -> 8, held-out mean unchanged to
#: 0.1 um (with :func:`curvature_scale` as well: expg 10).
FINAL_LOGLIK_TOL = 0.1
#: The last refinement on at least this many sites stops at :data:`FINAL_LOGLIK_TOL` and
#: is scaled by :func:`curvature_scale` (below, an evaluation costs milliseconds, and a
#: screen on a subset keeps :data:`LOGLIK_TOL` for its ranking).
FINAL_MIN_SITES = 1000
#: Sites of the subset on which :func:`curvature_scale` estimates the curvature.
CURVATURE_SITES = 500

__all__ = ["ParamSpace", "OptimResult", "maximize_likelihood", "boxmin", "conditioning_floor", "rescreen"]


def conditioning_floor(lik: Likelihood, eta: float, lo: float, hi: float, power=None,
                       max_cond: float = 1e10, steps: int = 10) -> float:
    """Smallest isotropic theta in [lo, hi] with cond(R(theta) + eta I) <= max_cond.

    For gauss and exp, R(theta) = R(theta') o R(theta - theta') (Hadamard product with a
    correlation matrix) for theta >= theta' componentwise, and by Schur's theorem
    lambda_min cannot decrease: the isotropic corner bounds the conditioning of every
    anisotropic theta above it (lambda_max <= m always).  For the other models it is the
    same heuristic.  Bisection in log theta, one Cholesky per step.  ``power`` is the
    ``expg`` exponent used (the largest allowed, the worst case).
    """
    n = lik.n

    def ok(t):
        th = np.full(n, t)
        if power is not None:
            th = np.append(th, power)
        try:
            st = lik.factor(th, eta)
        except SingularMatrixError:
            return False
        return st.rcond() >= 1.0 / max_cond

    if ok(lo):
        return lo
    if not ok(hi):
        return hi
    a, b = np.log(lo), np.log(hi)
    for _ in range(steps):
        mid = 0.5 * (a + b)
        if ok(np.exp(mid)):
            b = mid
        else:
            a = mid
    return float(np.exp(b))


@dataclass
class ParamSpace:
    """Map between optimiser vectors and ``(theta, eta)``.

    ``x = [log theta_free..., (p for expg), (log eta if estimated)]``; with ``isotropic`` a
    single log theta is shared by all dimensions.
    """

    n: int
    expg: bool
    isotropic: bool
    estimate_eta: bool
    eta_fixed: float
    theta_lo: np.ndarray  # (n,) bounds on theta_k (k < n)
    theta_hi: np.ndarray
    p_bounds: tuple[float, float]
    eta_bounds: tuple[float, float]

    @property
    def n_free_theta(self) -> int:
        return 1 if self.isotropic else self.n

    @property
    def size(self) -> int:
        return self.n_free_theta + int(self.expg) + int(self.estimate_eta)

    def bounds(self) -> list[tuple[float, float]]:
        if self.isotropic:
            b = [(float(np.log(self.theta_lo.max())), float(np.log(self.theta_hi.min())))]
        else:
            b = list(zip(np.log(self.theta_lo).tolist(), np.log(self.theta_hi).tolist()))
        if self.expg:
            b.append(tuple(map(float, self.p_bounds)))
        if self.estimate_eta:
            b.append((float(np.log(self.eta_bounds[0])), float(np.log(self.eta_bounds[1]))))
        return b

    def unpack(self, x):
        x = np.asarray(x, dtype=float)
        k = self.n_free_theta
        th = np.exp(x[:k])
        if self.isotropic:
            th = np.full(self.n, th[0])
        if self.expg:
            th = np.append(th, x[k])
            k += 1
        eta = float(np.exp(x[k])) if self.estimate_eta else self.eta_fixed
        return th, eta

    def pack(self, theta, eta):
        theta = np.asarray(theta, dtype=float)
        n = self.n
        lt = np.log(theta[:n])
        x = [np.array([lt.mean()])] if self.isotropic else [lt]
        if self.expg:
            x.append(theta[n:n + 1])
        if self.estimate_eta:
            x.append(np.array([np.log(eta)]))
        return np.concatenate(x)

    def clip(self, x):
        b = np.array(self.bounds())
        return np.clip(x, b[:, 0], b[:, 1])

    def grad_x(self, theta, g_theta, eta, g_eta):
        """Chain rule from raw (theta, eta) gradients to x."""
        n = self.n
        gl = theta[:n] * g_theta[:n]
        g = [np.array([gl.sum()])] if self.isotropic else [gl]
        if self.expg:
            g.append(g_theta[n:n + 1])
        if self.estimate_eta:
            g.append(np.array([eta * g_eta]))
        return np.concatenate(g)


def curvature_scale(lik: Likelihood, space: ParamSpace, x0, sites: int = CURVATURE_SITES,
                    h: float = 1e-3) -> np.ndarray | None:
    """Square roots of the diagonal curvatures of the objective at ``x0``, estimated by
    differences of gradients on ``sites`` random sites of ``lik``: the scaling that makes
    L-BFGS-B's first steps about the right length in every parameter.

    ``psi`` is a mean over the sites, so its curvature hardly depends on how many there are
    (the shape of the likelihood does, near the optimum: that is L-BFGS-B's to learn).
    Series C of the UR10 set (2,218 sites), expg from the screen's optimum, both at
    :data:`FINAL_LOGLIK_TOL`: 18 full-size evaluations unscaled, 10 scaled (and a slightly
    better optimum), for ~0.2 s of 500-site gradients.
    None where the subset's matrix is singular at ``x0``.
    """
    m = lik.m
    idx = np.sort(np.random.default_rng(0).choice(m, sites, replace=False)) if sites < m else np.arange(m)
    sub = Likelihood(lik.S[idx], lik.Y[idx], lik.F[idx], lik.corr)
    hi = np.array(space.bounds())[:, 1]

    def grad(x):
        th, eta = space.unpack(x)
        _, gt, ge, _ = sub.value_and_grad(th, eta)
        return space.grad_x(th, gt, eta, ge)

    x0 = np.asarray(x0, float)
    try:
        g0 = grad(x0)
        d = np.empty(len(x0))
        for i in range(len(x0)):
            step = h if x0[i] + h <= hi[i] else -h
            x = x0.copy()
            x[i] += step
            d[i] = abs((grad(x)[i] - g0[i]) / step)
    except (SingularMatrixError, ValueError):   # ValueError: F ill-conditioned on the subset
        return None
    if not np.all(np.isfinite(d)) or d.max() <= 0.0:
        return None
    # a parameter the data hardly sees (an input switched off) keeps a finite step
    return np.sqrt(np.maximum(d, 1e-4 * d.max()))


def _lbfgsb(lik: Likelihood, space: ParamSpace, x0s, maxiter, parallel, f_ref=None,
            first=None, tol: float = LOGLIK_TOL, scale_x=None):
    """L-BFGS-B from each start (in 2 threads when several), stopping once an iteration
    gains less than ``tol`` in log-likelihood; scipy results.

    ``f_ref`` is the objective at (about) the starts, for the tolerance (evaluated at the
    first start if not given); ``first = (f, grad_x)`` already evaluated at the (single)
    start is used as L-BFGS-B's first evaluation instead of evaluating it again.
    ``scale_x`` (see :func:`curvature_scale`): the search runs in ``z = scale_x * x``.
    """
    bounds = space.bounds()
    D = np.ones(space.size) if scale_x is None else np.asarray(scale_x, float)
    if f_ref is None or not np.isfinite(f_ref):
        f_ref = lik.value(*space.unpack(x0s[0]))
    # stop when an iteration gains less than LOGLIK_TOL in log-likelihood (psi = -2 logL/(m p))
    scale = 2.0 / (lik.m * lik.p)
    ftol = tol * scale / max(1.0, abs(f_ref)) if np.isfinite(f_ref) else 1e-9
    gtol = 10 * tol * scale

    zbounds = [(lo * d, hi * d) for (lo, hi), d in zip(bounds, D)]

    def run(x0):
        x0 = np.array(x0, dtype=float)
        cache = [(x0 * D, first[0], first[1] / D)] if first is not None else []

        def fun(z):
            if cache:
                zc, fc, gc = cache.pop()
                if np.array_equal(zc, z):
                    return fc, gc
            th, eta = space.unpack(z / D)
            try:
                f, gt, ge, _ = lik.value_and_grad(th, eta)
            except SingularMatrixError:
                return 1e10, np.zeros_like(z)
            return f, space.grad_x(th, gt, eta, ge) / D

        from scipy.optimize import minimize   # here: scipy.optimize costs 0.2 s at every start-up

        res = minimize(fun, x0 * D, jac=True, method="L-BFGS-B", bounds=zbounds,
                       options={"maxiter": maxiter, "ftol": ftol, "gtol": gtol, "maxcor": 20})
        res.x = np.clip(res.x / D, [lo for lo, _ in bounds], [hi for _, hi in bounds])
        return res

    if len(x0s) > 1 and parallel:
        # LAPACK and the big numpy loops release the GIL: starts run side by side
        with ThreadPoolExecutor(max_workers=min(len(x0s), 2)) as ex:
            return list(ex.map(run, x0s))
    return [run(x0) for x0 in x0s]


@dataclass
class OptimResult:
    theta: np.ndarray
    eta: float
    objective: float
    n_evals: int
    success: bool
    message: str
    starts: list = field(default_factory=list)   # (x0, final objective, nfev, message)
    at_bounds: list = field(default_factory=list)  # names of parameters on a bound
    n_evals_coarse: int = 0                        # evaluations on the coarse subset
    optima: list = field(default_factory=list)     # final x of every start, best first
    coarse_starts: list = field(default_factory=list)


def _refine(lik: Likelihood, space: ParamSpace, cands, maxiter, keep: int = 1,
            parallel: bool = False, tol: float = LOGLIK_TOL,
            precondition: bool = False) -> "OptimResult | None":
    """L-BFGS-B runs on ``lik`` from the best ``keep`` of the candidate vectors ``cands``
    (judged by the objective), scaled by :func:`curvature_scale` at the best with
    ``precondition``.  The result's ``optima`` lists the refined optima, best first, then
    the other candidates (for a next, larger level to judge).  None if no candidate gives a
    finite objective or every run fails."""
    evals0 = lik.n_evals
    first = None
    if len(cands) == 1:
        # value and gradient at the start, reused as L-BFGS-B's first evaluation
        th, eta = space.unpack(cands[0])
        try:
            f0, gt, ge, _ = lik.value_and_grad(th, eta)
            first = (f0, space.grad_x(th, gt, eta, ge))
        except SingularMatrixError:
            f0 = np.inf
        fv = [f0]
    else:
        fv = [lik.value(*space.unpack(x)) for x in cands]
    order = [i for i in np.argsort(fv) if np.isfinite(fv[i])]
    if not order:
        return None
    chosen = order[:keep]
    scale_x = curvature_scale(lik, space, cands[chosen[0]]) if precondition else None
    results = _lbfgsb(lik, space, [cands[i] for i in chosen], maxiter, parallel=parallel,
                      f_ref=fv[chosen[0]], first=first, tol=tol, scale_x=scale_x)
    runs = sorted([(float(r.fun), i, r) for i, r in zip(chosen, results) if float(r.fun) < 1e9],
                  key=lambda t: t[0])
    if not runs:
        return None
    f, i0, res = runs[0]
    th, eta = space.unpack(res.x)
    starts = [(cands[i], fr, int(r.nfev), str(r.message)) for fr, i, r in runs]
    out = OptimResult(th, eta, f, lik.n_evals - evals0, True, str(res.message), starts,
                      _at_bounds(space, res.x))
    out.optima = [r.x for _, _, r in runs] + [cands[i] for i in order[keep:]]
    return out


#: Relative nuggets (and expg exponents) re-screened with the best start of a larger level
#: (see :func:`rescreen`).
LEVEL_NUGGETS = (1e-5, 1e-4, 1e-3, 1e-2)
LEVEL_POWERS = (1.5, 1.9)


def rescreen(space: ParamSpace, x0, value):
    """Re-screen the nugget (and, for expg, the exponent) of the start ``x0`` on a larger set
    of sites: the nugget over :data:`LEVEL_NUGGETS`, then the exponent over
    :data:`LEVEL_POWERS` at the best nugget, judged by ``value(theta, eta)``.  Returns
    ``(x, f)`` of the best point (``x0`` itself when nothing beats it).

    A subset has fewer close pairs than the full data, so it cannot tell noise from
    short-range correlation: its optimum tends to a small nugget and, for expg, an exponent
    near 1, while the full data's optimum lies in another basin that L-BFGS-B does not reach
    from there (Series C, 2,218 points: the 500-site optimum of expg had nugget 5.5e-6 and
    exponent 1.1; from it the full likelihood's search ends at psi = -3.375, held-out mean
    0.114 mm; the basin at nugget 2.5e-4 and exponent 1.6 ends at -3.495, 0.104 mm).
    """
    x0 = np.asarray(x0, float)
    best = (x0, value(*space.unpack(x0)))
    if not (space.estimate_eta or space.expg):
        return best
    b = np.array(space.bounds())
    k = space.n_free_theta

    def trial(x):
        nonlocal best
        x = np.clip(x, b[:, 0], b[:, 1])
        if np.max(np.abs(x - best[0])) > 1e-9:
            f = value(*space.unpack(x))
            if f < best[1]:
                best = (x, f)

    if space.estimate_eta:
        base = best[0]
        for e in LEVEL_NUGGETS:
            x = base.copy()
            x[-1] = np.log(e)
            trial(x)
    if space.expg:
        base = best[0]
        for p in LEVEL_POWERS:
            x = base.copy()
            x[k] = p
            trial(x)
    return best


def revived(space: ParamSpace, x) -> list:
    """``x`` with the inputs it switched off (theta at the lower bound, or 1000 times below
    the largest) set back to the median of the others: a candidate for the next level.

    Once ``theta_k`` is near its lower bound the likelihood is flat in ``log theta_k`` and
    L-BFGS-B does not bring the input back, even where a larger set of sites needs it (m =
    500 reference problem: a 200-site optimum switched two of six inputs off; refined from
    there, held-out RMSE 0.0080 against 0.0049 with all inputs).  Empty when none is off.
    """
    if space.isotropic:
        return []
    x = np.asarray(x, float)
    lt = x[:space.n]
    lo = np.log(space.theta_lo)
    off = (lt <= lo + 1e-6) | (lt < lt.max() - np.log(1e3))
    if not off.any() or off.all():
        return []
    y = x.copy()
    y[:space.n][off] = np.median(lt[~off])
    return [space.clip(y)]


def _screen_points(space: ParamSpace, theta0) -> list[np.ndarray]:
    """Deterministic candidate starts (optimiser vectors)."""
    b = np.array(space.bounds())
    pts = []
    if theta0 is not None:
        pts.append(space.clip(space.pack(theta0[0], theta0[1])))
    # isotropic grid of correlation scales (normalised inputs), clipped into the bounds
    lo_t = np.log(space.theta_lo.max())
    hi_t = np.log(space.theta_hi.min())
    grid_t = np.unique(np.clip(np.log(np.geomspace(0.01, 5.0, 5)), lo_t, hi_t))
    grid_p = [1.0, 1.9] if space.expg else [None]
    if space.estimate_eta:
        le0, le1 = np.log(space.eta_bounds[0]), np.log(space.eta_bounds[1])
        grid_e = np.unique(np.clip(np.log([1e-4, 1e-2]), le0, le1))
    else:
        grid_e = [None]
    k = space.n_free_theta
    for t in grid_t:
        for pp in grid_p:
            for e in grid_e:
                x = [np.full(k, t)]
                if pp is not None:
                    x.append([pp])
                if e is not None:
                    x.append([e])
                pts.append(np.clip(np.concatenate(x), b[:, 0], b[:, 1]))
    return pts


def maximize_likelihood(lik: Likelihood, space: ParamSpace, theta0=None, n_starts: int = 2,
                        maxiter: int = 200, optimizer: str = "lbfgsb",
                        parallel: bool = True, coarse=None, direct: bool = False,
                        keep: int = 1, final_tol: float | None = None,
                        rescreen_start: bool = True) -> OptimResult:
    """Minimise the objective ``psi`` over ``space``.

    Parameters
    ----------
    theta0 : (theta, eta) or None
        A user start, screened along with the built-in grid.
    n_starts : int
        Number of best screen points refined by L-BFGS-B.
    optimizer : 'lbfgsb' or 'boxmin'
        'boxmin' runs DACE's pattern search (objective only) from ``theta0`` or the best
        screen point, for reference.
    coarse : Likelihood, list of Likelihood, or None
        The same problem on a subset of the sites (or nested subsets, smallest first).  The
        screen and the multi-start search run on the smallest (each evaluation much
        cheaper), then one L-BFGS-B run on each larger level, and finally on the full data,
        refines the optimum of the level below.  ``n_evals`` counts full-size evaluations,
        ``n_evals_coarse`` the subset ones.
    direct : bool
        With ``theta0`` (one ``(theta, eta)`` pair or a list of them): one L-BFGS-B run on
        the full data from the best of them (the first re-screened, see :func:`rescreen`),
        no screen, no coarse levels (a warm start from nearby optima).
    rescreen_start : bool
        With ``direct``: re-screen the first start (False when it was re-screened at about
        this density of sites already).
    keep : int
        With ``coarse``: L-BFGS-B runs on this level from the best ``keep`` candidates of
        the level below (the coarse levels themselves keep :data:`COARSE_KEEP`, so that a
        second basin found on a small subset is still judged on the larger ones).
    final_tol : float or None
        Log-likelihood gain per iteration below which the refinement on all sites from a
        warm start (``direct``, or after ``coarse`` levels) stops.  None:
        :data:`FINAL_LOGLIK_TOL` from :data:`FINAL_MIN_SITES` sites on, else
        :data:`LOGLIK_TOL`, at which the built-in multi-start search and the coarse levels
        always stop.

    Raises
    ------
    FitError
        If every start fails (R singular everywhere tried) or no finite optimum is found.
    """
    bounds = space.bounds()
    # the last refinement (this call, not a coarse level's) on many sites
    big = final_tol is None and lik.m >= FINAL_MIN_SITES
    if final_tol is None:
        final_tol = FINAL_LOGLIK_TOL if big else LOGLIK_TOL
    if direct and theta0 is not None and optimizer == "lbfgsb":
        starts = theta0 if isinstance(theta0, list) else [theta0]
        cands = [space.clip(space.pack(t, e)) for t, e in starts]
        if rescreen_start:
            cands[0], _ = rescreen(space, cands[0], lik.value)
        out = _refine(lik, space, cands, maxiter, tol=final_tol, precondition=big)
        if out is not None:
            return out
        # the start is unusable (singular): full search
    if coarse is not None and optimizer == "lbfgsb":
        levels = list(coarse) if isinstance(coarse, (list, tuple)) else [coarse]
        rc = maximize_likelihood(levels[-1], space, theta0=theta0, n_starts=n_starts,
                                 maxiter=maxiter, parallel=parallel, coarse=levels[:-1] or None,
                                 keep=min(n_starts, COARSE_KEEP), final_tol=LOGLIK_TOL)
        # the optima and candidates of the level below (those not within 0.01 of one
        # already taken), judged on this level's data
        cands = []
        for x in (rc.optima or [space.pack(rc.theta, rc.eta)]):
            x = space.clip(x)
            if all(np.max(np.abs(x - c)) > 0.01 for c in cands):
                cands.append(x)
        if lik.m >= RESCREEN_RATIO * levels[-1].m:   # see rescreen
            cands[0], _ = rescreen(space, cands[0], lik.value)
        cands += revived(space, cands[0])
        out = _refine(lik, space, cands, maxiter, parallel=parallel,
                      keep=max(keep, min(n_starts, COARSE_KEEP)) if lik.m <= KEEP_BOTH_MAX else keep,
                      tol=final_tol, precondition=big)
        if out is not None:
            out.n_evals_coarse = rc.n_evals + rc.n_evals_coarse
            out.coarse_starts = rc.starts
            return out
        # the subset optimum is unusable on the full data: full search
    evals0 = lik.n_evals
    screen = []
    for x in _screen_points(space, theta0):
        th, eta = space.unpack(x)
        screen.append((lik.value(th, eta), x))
    finite = [s for s in screen if np.isfinite(s[0])]
    if not finite:
        raise FitError(f"the correlation matrix is singular at every start for corr={lik.corr!r}; "
                       "use a nugget (nugget='estimate') or raise the lower theta bound")
    finite.sort(key=lambda s: s[0])

    if optimizer == "boxmin":
        x0 = finite[0][1]
        b = np.array(bounds)
        # boxmin works on positive parameters: theta and eta as such, p as such
        k = space.n_free_theta
        pos_lo = b[:, 0].copy()
        pos_hi = b[:, 1].copy()
        logmask = np.ones(len(x0), bool)
        if space.expg:
            logmask[k] = False
        t0 = np.where(logmask, np.exp(x0), x0)
        lo = np.where(logmask, np.exp(pos_lo), pos_lo)
        hi = np.where(logmask, np.exp(pos_hi), pos_hi)

        def fb(t):
            x = np.where(logmask, np.log(t), t)
            th, eta = space.unpack(x)
            return lik.value(th, eta)

        t, f, nv = boxmin(fb, t0, lo, hi)
        if not np.isfinite(f):
            raise FitError("boxmin found no finite objective; try other bounds")
        x = np.where(logmask, np.log(t), t)
        th, eta = space.unpack(x)
        return OptimResult(th, eta, f, lik.n_evals - evals0, True, "boxmin", [(x0, f, nv, "boxmin")],
                           _at_bounds(space, x))

    chosen = [x0 for _, x0 in finite[:max(1, n_starts)]]
    results = _lbfgsb(lik, space, chosen, maxiter, parallel, f_ref=finite[0][0])
    best = None
    starts = []
    for x0, res in zip(chosen, results):
        f = float(res.fun)
        starts.append((x0, f, int(res.nfev), str(res.message)))
        if f < 1e9 and (best is None or f < best[0]):
            best = (f, res.x, res)
    if best is None:
        raise FitError(f"L-BFGS-B failed from every start for corr={lik.corr!r} "
                       "(correlation matrix singular along the search); use a nugget")
    f, x, res = best
    # never return something worse than the best screened point
    if finite[0][0] < f:
        f, x = finite[0]
    th, eta = space.unpack(x)
    out = OptimResult(th, eta, float(f), lik.n_evals - evals0, True, str(res.message), starts,
                      _at_bounds(space, x))
    out.optima = [r.x for r in sorted(results, key=lambda r: float(r.fun)) if float(r.fun) < 1e9]
    return out


def _at_bounds(space: ParamSpace, x) -> list[str]:
    b = np.array(space.bounds())
    names = (["log theta"] if space.isotropic else [f"log theta[{k}]" for k in range(space.n)])
    if space.expg:
        names.append("p")
    if space.estimate_eta:
        names.append("log nugget")
    tol = 1e-6 * np.maximum(1.0, np.abs(b).max(axis=1))
    return [nm for nm, xi, (lo, hi), t in zip(names, x, b, tol) if xi <= lo + t or xi >= hi - t]


# --------------------------------------------------------------------------------------
# DACE boxmin (Lophaven, Nielsen, Sondergaard 2002), for reference.


def boxmin(fun, t0, lo, up):
    """DACE's ``boxmin``: minimise ``fun`` over positive box ``lo <= t <= up``.

    Pattern search with multiplicative steps (``start``, then ``kmax`` rounds of
    ``explore`` and ``move``), objective values only.  Returns ``(t, f, n_evals)``.
    """
    t = np.array(t0, dtype=float).ravel()
    lo = np.array(lo, dtype=float).ravel()
    up = np.array(up, dtype=float).ravel()
    p = t.size
    nv = 0

    def f_(x):
        nonlocal nv
        nv += 1
        return fun(x)

    # ---- start
    D = 2.0 ** (np.arange(1, p + 1) / (p + 2))
    ee = up == lo
    D[ee] = 1.0
    t[ee] = up[ee]
    ng = np.flatnonzero((t < lo) | (up < t))
    if ng.size:
        t[ng] = (lo[ng] * up[ng] ** 7) ** (1.0 / 8.0)
    ne = np.flatnonzero(D != 1.0)
    f = f_(t)
    if not np.isfinite(f):
        return t, f, nv
    if ng.size > 1:
        d0, d1 = 16.0, 2.0
        q = ng.size
        th, fh = t.copy(), f
        jdom = ng[0]
        for k in range(q):
            j = ng[k]
            fk = fh
            DD = np.ones(p)
            DD[ng] = 1.0 / d1
            DD[j] = 1.0 / d0
            alpha = np.min(np.log(lo[ng] / th[ng]) / np.log(DD[ng])) / 5.0
            v = DD ** alpha
            tk = th.copy()
            for _ in range(4):
                tt = tk * v
                ff = f_(tt)
                if ff <= fk:
                    tk, fk = tt, ff
                    if ff <= f:
                        t, f, jdom = tt.copy(), ff, j
                else:
                    break
        if jdom > 0:
            D[[0, jdom]] = D[[jdom, 0]]

    kmax = 2 if p <= 2 else min(p, 4)
    for _ in range(kmax):
        th = t.copy()
        # ---- explore
        for j in ne:
            tt = t.copy()
            DDj = D[j]
            if t[j] == up[j]:
                atbd = True
                tt[j] = t[j] / np.sqrt(DDj)
            elif t[j] == lo[j]:
                atbd = True
                tt[j] = t[j] * np.sqrt(DDj)
            else:
                atbd = False
                tt[j] = min(up[j], t[j] * DDj)
            ff = f_(tt)
            if ff < f:
                t, f = tt, ff
            elif not atbd:
                tt = tt.copy()
                tt[j] = max(lo[j], t[j] / DDj)
                ff = f_(tt)
                if ff < f:
                    t, f = tt, ff
        # ---- move
        v = t / th
        if np.all(v == 1.0):
            D = np.roll(D, -1) ** 0.2
            continue
        rept = True
        while rept:
            tt = np.minimum(up, np.maximum(lo, t * v))
            ff = f_(tt)
            if ff < f:
                t, f = tt, ff
                v = v * v
            else:
                rept = False
            if np.any((tt == lo) | (tt == up)):
                rept = False
        D = np.roll(D, -1) ** 0.25
    return t, f, nv
