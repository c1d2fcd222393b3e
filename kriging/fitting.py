"""The stages of :meth:`kriging.Kriging.fit` after the data are normalised: the likelihood
search of each output group (on nested coarse levels, or from a warm start), the nugget
re-screen and the solve on all sites of the 'subset' method, and the neighbourhoods of the
'local' one.  :class:`FitStages` is a base of :class:`~kriging.Kriging`; its methods set the
estimator's learned attributes (``states_``, ``optim_``, ``n_evals_``, ...).
"""

from __future__ import annotations

import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .correlation import expand_theta
from .errors import FitError, SingularMatrixError
from .likelihood import ExactObjective, GLSState, Likelihood, gls_solve
from .local import N_NEIGHBORS, LocalPredictor, metric_scale
from .memory import release_free_memory
from .optimize import RESCREEN_RATIO, ParamSpace, conditioning_floor, maximize_likelihood, rescreen
from .scaling import LOCAL_TOLERANCE, RESCREEN_SIZE, ml_subset, search_sites

__all__ = ["FitStages", "coarse_levels", "COARSE_SIZE", "COARSE_FACTOR", "MAX_COND"]

#: Largest condition number of R + nugget I the default bounds allow.
MAX_COND = 1e10
#: Most threads fitting the output groups of ``theta_per_output`` side by side (one per
#: group: with p = 3 on 2 cores, 2 threads leave one core idle while the last group runs).
_GROUP_THREADS = 4
#: Size of the smallest subset of the coarse search (see ``coarse``), and the factor
#: between the sizes of its nested levels.
COARSE_SIZE = 200
COARSE_FACTOR = 4


def coarse_levels(m: int) -> list[np.ndarray]:
    """Nested (seeded) random subsets of ``range(m)`` for the coarse search: sizes 200, 800,
    3200, ... up to m / 2 (the first as drawn before there were several levels)."""
    if 2 * COARSE_SIZE > m:
        return []
    rng = np.random.default_rng(0)
    first = rng.choice(m, COARSE_SIZE, replace=False)
    rest = np.setdiff1d(np.arange(m), first)
    order = np.concatenate([first, rng.permutation(rest)])
    out, size = [], COARSE_SIZE
    while 2 * size <= m:
        out.append(np.sort(order[:size]))
        size *= COARSE_FACTOR
    return out


class FitStages:
    """The likelihood search and solves of :meth:`kriging.Kriging.fit` (see the module
    docstring)."""

    def _fit_large(self, S, Yn, F, method, groups, n, estimate, base_nugget, theta_user,
                   isotropic, lo, hi, eb):
        """'subset' and 'local': parameters from a likelihood search on a random subset (or
        the given theta), then one exact solve on all sites ('subset') or the subset's trend
        and variance with local kriging ('local')."""
        m = S.shape[0]
        sub = ml_subset(m, search_sites(method, m, self.subset_size))
        self.ml_sites_ = sub
        self.nugget_sites_ = len(sub)
        solvers = [lambda th, eta, g=g: gls_solve(S, Yn[:, g], F, self.corr, th, eta) for g in groups]
        if self.optimize:
            self._fit_groups(S[sub], Yn[sub], F[sub], groups, n, estimate, base_nugget, theta_user,
                             isotropic, lo, hi, eb)
            # the subset's states only where the 'local' method uses them: their O(s^2 n)
            # pairs must not stay in memory through the solve on all sites
            at = [(st.theta, st.eta, st if method == "local" else None) for st in self.states_]
            self.states_ = None
            v = ml_subset(m, RESCREEN_SIZE, seed=1)
            if len(v) >= RESCREEN_RATIO * len(sub) and self.optimizer == "lbfgsb":
                # the subset cannot see the nugget: re-screen it on more sites
                objs = [ExactObjective(S[v], Yn[np.ix_(v, g)], F[v], self.corr) for g in groups]
                at = [self._rescreen(obj, res.space, th, eta)
                      for obj, (th, eta, _), res in zip(objs, at, self.optim_)]
                self.nugget_sites_ = len(v)
                if len(v) == m:      # the solve below on the same sites: R is reused
                    solvers = [obj.solve for obj in objs]
                del objs             # else their R (RESCREEN_SIZE^2) is not needed any more
        else:
            self.groups_, self.optim_, self.at_bounds_ = groups, [], []
            self.n_evals_ = self.n_evals_coarse_ = 0
            self.theta_lower_ = lo
            at = [(theta_user, base_nugget, None)] * len(groups)
        release_free_memory()    # the search's freed arrays, before the m x m matrices
        states = []
        for g, (th, eta, st_sub), solve in zip(groups, at, solvers):
            if method == "subset":
                states.append(solve(th, eta))
                continue
            if st_sub is None:
                st_sub = gls_solve(S[sub], Yn[np.ix_(sub, g)], F[sub], self.corr, th, eta)
            states.append(GLSState(theta=np.array(th, float), eta=float(eta), C=None, Ft=None, G=None,
                                   beta=st_sub.beta, gamma=None, sigma2=st_sub.sigma2,
                                   logdet=st_sub.logdet, objective=st_sub.objective))
        self.states_ = states

    def _rescreen(self, objective, space, theta, eta):
        """:func:`kriging.optimize.rescreen` of ``(theta, eta)`` judged by the exact likelihood
        ``objective`` (an :class:`~kriging.likelihood.ExactObjective`); returns
        ``(theta, eta, None)``."""
        x, _ = rescreen(space, space.pack(theta, eta), objective)
        th, e = space.unpack(x)
        return th, e, None

    def _local_size(self) -> int:
        """Sites per neighbourhood of the local predictor as the model is set now: the user's
        ``n_neighbors``, else the size a passing :meth:`local_check` chose, else
        :data:`kriging.local.N_NEIGHBORS`."""
        checked = getattr(self, "local_check_", None) or {}
        chosen = checked.get("n_neighbors") if checked.get("agrees") else None
        return int(self.n_neighbors or chosen or N_NEIGHBORS)

    def _build_local(self, n_neighbors: int | None = None):
        """The local predictor of each output group (see :class:`kriging.local.LocalPredictor`)
        with ``n_neighbors`` sites per neighbourhood (default :meth:`_local_size`):
        interpolating the exact predictor where there is a global solve; float32 correlations
        where their rounding stays below a quarter of what the check allows (in noise SDs,
        the smallest its predictive SD can be)."""
        n = self.n_features_in_
        size = n_neighbors or self._local_size()
        self.local_ = [
            LocalPredictor.build(self.corr, st.theta, st.eta, self.S_, self.F_, self.Y_[:, g], st.beta,
                                 scale=metric_scale(self.corr, st.theta, n),
                                 n_neighbors=size, gamma=st.gamma,
                                 tol=0.25 * LOCAL_TOLERANCE * np.sqrt(st.eta * st.sigma2))
            for g, st in zip(self.groups_, self.states_)]

    def _fit_groups(self, S, Yn, F, groups, n, estimate, base_nugget, theta_user, isotropic,
                    lo, hi, eb):
        self.groups_ = groups
        m = S.shape[0]
        levels = []
        if (self.optimize and self.coarse and self.start is None and self.optimizer == "lbfgsb"
                and F.shape[1] <= COARSE_SIZE // 20):
            levels = coarse_levels(m)

        n_starts = self.n_starts
        if n_starts is None:
            n_starts = 1 if self.theta_per_output else 2

        # site-pair arrays computed once, shared by the groups' likelihoods
        base = Likelihood(S, Yn[:, groups[0]], F, self.corr)
        cbases = [Likelihood(S[c], Yn[np.ix_(c, groups[0])], F[c], self.corr) for c in levels]

        def one(g, parallel):
            lik = Likelihood(S, Yn[:, g], F, self.corr, pairs=base)
            if not self.optimize:
                return lik.factor(theta_user, base_nugget), None, lo
            glo = lo
            if self.theta_bounds is None and not estimate:
                floor = conditioning_floor(
                    lik, base_nugget, float(lo.max()), float(hi.min()),
                    power=float(self.power_bounds[1]) if self.corr == "expg" else None,
                    max_cond=MAX_COND)
                glo = np.maximum(lo, floor)
            space = ParamSpace(n=n, expg=self.corr == "expg", isotropic=isotropic,
                               estimate_eta=estimate, eta_fixed=base_nugget,
                               theta_lo=glo, theta_hi=hi,
                               p_bounds=tuple(map(float, self.power_bounds)), eta_bounds=eb)
            start = None
            if self.start is not None:
                pairs = self.start if isinstance(self.start, list) else [self.start]
                start = [(expand_theta(self.corr, t, n), float(e) if estimate else base_nugget)
                         for t, e in pairs]
            elif theta_user is not None:
                start = (theta_user, 1e-3 if estimate else base_nugget)
            coarse = [Likelihood(S[c], Yn[np.ix_(c, g)], F[c], self.corr, pairs=b)
                      for c, b in zip(levels, cbases)] or None
            res = maximize_likelihood(lik, space, theta0=start, n_starts=n_starts,
                                      optimizer=self.optimizer, parallel=parallel, coarse=coarse,
                                      direct=self.start is not None,
                                      rescreen_start=self.rescreen_start)
            res.space = space
            try:
                st = lik.state(res.theta, res.eta)
            except SingularMatrixError as e:  # pragma: no cover - optimiser returns finite
                raise FitError(f"optimum is numerically singular: {e}") from e
            finally:
                lik.release()
                for c in coarse or ():
                    c.release()
            return st, res, glo

        if len(groups) > 1:
            with ThreadPoolExecutor(max_workers=min(len(groups), _GROUP_THREADS)) as ex:
                out = list(ex.map(lambda g: one(g, False), groups))
        else:
            out = [one(groups[0], True)]
        self.states_ = [o[0] for o in out]
        self.optim_ = [o[1] for o in out if o[1] is not None]
        self.theta_lower_ = out[0][2] if len(out) == 1 else np.vstack([o[2] for o in out])
        self.n_evals_ = sum(r.n_evals for r in self.optim_)
        self.n_evals_coarse_ = sum(r.n_evals_coarse for r in self.optim_)
        self.at_bounds_ = []
        for g, r in zip(groups, self.optim_):
            self.at_bounds_ += ([f"output {j}: {b}" for j in g for b in r.at_bounds]
                                if self.theta_per_output else r.at_bounds)
            if not any("CONVERGENCE" in s[3] or s[3] == "boxmin" for s in r.starts):
                warnings.warn(f"kriging ({self.corr}): L-BFGS-B did not report convergence "
                              f"({r.message}); returning the best point found",
                              RuntimeWarning, stacklevel=3)
