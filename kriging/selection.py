"""Selection of the correlation model by cross-validation (the paper's figure 5).

Every model is judged by the closed-form cross-validated error of a fitted model (leave-one-
out or k-fold, :mod:`kriging.validation`), never by held-out data, which the caller keeps.

Small m (at most :data:`SCREEN_MIN` sites): each model is fitted as a user would fit it
(maximum likelihood on all sites) and cross-validated.

Larger m: in two stages, so that the seven maximum-likelihood searches do not each cost the
full-size evaluations of one:

1. *screen*: each model's likelihood is maximised on :data:`SCREEN_SIZE` random sites, the
   model is solved exactly on all sites (on :data:`SCREEN_SOLVE_MAX` random sites beyond)
   and cross-validated there;
2. *final*: the :data:`FINALISTS` best are fitted as a user would (``Kriging(corr).fit``,
   which picks the scalable method by m), warm-started from their screen optimum, and
   cross-validated on all sites.  ``expg`` contains ``exp`` (p = 1) and ``gauss`` (p = 2):
   when either is a finalist, ``expg`` is one too, fitted after them and started also
   from their optima (exponent 1 or 2), so that it ends at least as likely as they do.
   Its screen optimum is the one a subset misjudges most: on 500 of Series C's 2,218
   points the exponent came out ~1.0 and the nugget ~100x too small, against 1.6 at full
   density; refined from there alone, the search needed ~50 full-size evaluations.

Models are fitted two at a time (threads; LAPACK and numpy release the GIL) when two sets
of dense matrices fit in :data:`kriging.scaling.DENSE_MEMORY`, in the screen as among the
finalists; expg waits for exp or gauss only when one of them is a finalist.  A finalist's
nugget is re-screened on the sites of its search (:func:`kriging.optimize.rescreen`) only when
the screen judged it on fewer than a third of them.

The ranking keeps every row (the screened ones marked ``stage='screen'``); the best row
is the selection.  :func:`select` returns the fitted models, so a caller can predict with
any of them.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from .correlation import CORRELATIONS
from .crosscorr import blas_single_thread
from .memory import release_free_memory
from .model import Kriging
from .optimize import RESCREEN_RATIO
from .scaling import DENSE_MEMORY, ml_subset, search_sites
from .validation import error_stats, kfold_residuals, loo_residuals

__all__ = ["select", "Selection", "SCREEN_MIN", "SCREEN_SIZE", "SCREEN_SOLVE_MAX", "FINALISTS"]

#: Up to this many sites every model is fitted in full (one stage).
SCREEN_MIN = 800
#: Sites of each model's likelihood search in the screen.
SCREEN_SIZE = 500
#: Sites each screened model is solved and cross-validated on (all sites up to this).
SCREEN_SOLVE_MAX = 2000
#: Models refitted in full after the screen (plus expg when exp or gauss is one).
FINALISTS = 2
#: Beyond this many sites a model's Cholesky factor is dropped once it is cross-validated
#: (seven of them would otherwise stay in memory; one exact solve brings a factor back).
FACTORS_KEPT_MAX = 1000
#: Models that nest others: a finalist among the values brings the key in.
_NESTING = {"expg": ("exp", "gauss")}
#: The expg exponent at which a nested model is reproduced.
_POWER = {"exp": 1.0, "gauss": 2.0}


@dataclass
class Selection:
    """Result of :func:`select`.

    ``table`` holds one row per correlation model, best first: ``corr``, ``rank``, the
    :func:`~kriging.validation.error_stats` of its cross-validated errors, ``fit_time`` (s),
    ``n_evals``, ``stage`` ('full', 'screen' or 'final'), ``n_cv`` (sites cross-validated)
    and ``error`` (message) for a model that could not be fitted.
    """

    table: list[dict]
    models: dict = field(default_factory=dict)
    residuals: dict = field(default_factory=dict)
    criterion: str = "rmse"
    cv: str = "loo"

    @property
    def best(self) -> str:
        """Name of the best correlation model."""
        return self.table[0]["corr"]

    @property
    def best_model(self) -> Kriging:
        return self.models[self.best]

    @property
    def ranking(self) -> list[str]:
        return [row["corr"] for row in self.table if row.get("error") is None]

    def __str__(self) -> str:
        head = (f"{'rank':>4}  {'model':<10}{'max':>10}{'min':>10}{'mean':>10}{'std':>10}"
                f"{'rmse':>10}{'fit s':>8}{'evals':>6}  stage")
        lines = [f"cross-validation: {self.cv}, ranked by {self.criterion}", head]
        for row in self.table:
            if row.get("error"):
                lines.append(f"{'-':>4}  {row['corr']:<10}failed: {row['error']}")
                continue
            lines.append(f"{row['rank']:>4}  {row['corr']:<10}{row['max']:>10.4f}{row['min']:>10.4f}"
                         f"{row['mean']:>10.4f}{row['std']:>10.4f}{row['rmse']:>10.4f}"
                         f"{row['fit_time']:>8.2f}{row['n_evals']:>6d}  {row['stage']}"
                         + (f" ({row['n_cv']} sites)" if row["n_cv"] != row.get("n_sites") else ""))
        return "\n".join(lines)


def _cv(model, cv, seed):
    return loo_residuals(model) if cv == "loo" else kfold_residuals(model, k=int(cv), seed=seed)


def _fit_row(corr, X, Y, cv, seed, stage, params):
    """Fit one model and cross-validate it: (row, model, residuals)."""
    t0 = time.perf_counter()
    try:
        mdl = Kriging(corr=corr, **params).fit(X, Y)
        r = _cv(mdl, cv, seed)
    except (ValueError, np.linalg.LinAlgError) as e:
        return {"corr": corr, "error": str(e), "stage": stage}, None, None
    row = error_stats(r)
    row.update(corr=corr, fit_time=time.perf_counter() - t0, n_evals=int(mdl.n_evals_), error=None,
               stage=stage, n_cv=int(X.shape[0]))
    if X.shape[0] > FACTORS_KEPT_MAX:
        mdl.drop_factors()      # m^2 each; recomputed if ever needed (MSE, cross-validation)
        release_free_memory()   # before the next model's m^2 matrices
    return row, mdl, r


def select(X, Y, corrs=CORRELATIONS, cv="loo", criterion: str = "rmse", seed: int = 0,
           progress=None, screen: bool | None = None, **kriging_params) -> Selection:
    """Fit each correlation model and rank them by cross-validated error.

    Parameters
    ----------
    X, Y : training sites (m, n) and observations (m,) or (m, p).
    corrs : iterable of str
        Models to compare (default all seven).
    cv : 'loo' or int
        Closed-form leave-one-out (default) or closed-form k-fold with that many folds.
    criterion : {'rmse', 'mean', 'max', 'std'}
        Statistic of the per-point error norm used for the ranking.
    progress : callable, optional
        Called as ``progress(i, n, row)`` after each model (``row`` is its table row; with
        the screen, ``n`` counts the screened models and then grows by the finalists).
    screen : bool or None
        Two stages (screen, then finalists; see the module docstring).  None (default):
        for more than :data:`SCREEN_MIN` sites.
    **kriging_params
        Passed to every :class:`~kriging.Kriging` (``regr``, ``nugget``, ...).

    Returns
    -------
    Selection
        ``.best``, ``.best_model``, ``.table`` (paper-style max/min/mean/std), ``str()``
        prints the table.  A model that fails to fit is listed with its error, not raised,
        unless every model fails.
    """
    if criterion not in ("rmse", "mean", "max", "std"):
        raise ValueError(f"criterion must be rmse, mean, max or std, got {criterion!r}")
    for bad in ("corr", "start"):
        if bad in kriging_params:
            raise ValueError(f"select() does not take {bad}=...; pass the models to compare as corrs=...")
    corrs = list(corrs)
    if not corrs:
        raise ValueError("no correlation models to compare")
    X = np.asarray(X, float)
    Y = np.asarray(Y, float)
    m = X.shape[0]
    if screen is None:
        screen = m > SCREEN_MIN and kriging_params.get("optimize", True)
    run = _Run(len(corrs), progress)
    with blas_single_thread():
        if not screen:
            run.stage(lambda c: _fit_row(c, X, Y, cv, seed, "full", kriging_params), corrs, m)
        else:
            # 1. screen: ML on a subset, exact solve and cross-validation on (up to) all sites
            v = ml_subset(m, SCREEN_SOLVE_MAX, seed=seed + 1)
            Xv, Yv = X[v], Y[v]
            sp = dict(kriging_params, method="subset", subset_size=SCREEN_SIZE, n_starts=1)
            # two at a time only where the finalists are too (m, not len(v)): beyond, the
            # screen is a small part of the time, and two threads' heaps raised the peak
            # memory by ~0.3 GB on 9,529 sites
            run.stage(lambda c: _fit_row(c, Xv, Yv, cv, seed, "screen", sp), corrs, m)
            # 2. the finalists fitted as a user would, from their screen optimum
            final = _finalists(run.rows, criterion)
            run.total += len(final)
            refit = partial(_refit, run=run, final=final, X=X, Y=Y, cv=cv, seed=seed,
                            kriging_params=kriging_params)
            # a nesting model (expg) waits for the nested finalists it starts from (p = 1,
            # 2); one with none among the finalists runs with the others
            nested = [c for c in final if any(s in final for s in _NESTING.get(c, ()))]
            run.stage(refit, [c for c in final if c not in nested], m, keep_failed_screen=True)
            run.stage(refit, nested, m, keep_failed_screen=True)
    return run.selection(m, criterion, cv)


def _side_by_side(fit, names, sites):
    """``fit(c)`` for each name, in 2 threads when two sets of dense ``sites`` x ``sites``
    matrices fit in the memory budget (LAPACK and numpy's loops release the GIL); yields
    ``(name, result)`` in ``names``' order."""
    jobs = 2 if 2 * 16.0 * sites * sites <= DENSE_MEMORY and len(names) > 1 else 1
    with ThreadPoolExecutor(max_workers=jobs) as ex:
        yield from zip(names, ex.map(fit, names))


class _Run:
    """Rows, fitted models and residuals of one :func:`select` call, with its progress."""

    def __init__(self, total: int, progress):
        self.rows, self.models, self.resid = {}, {}, {}
        self.done, self.total, self.progress = 0, total, progress

    def stage(self, fit, names, sites, keep_failed_screen: bool = False):
        """Run ``fit`` (giving ``(row, model, residuals)``) for each name and keep the results;
        with ``keep_failed_screen`` a failed refit leaves the model's screen row in place."""
        for c, out in _side_by_side(fit, names, sites):
            if not keep_failed_screen or out[1] is not None or self.rows[c].get("error"):
                self.rows[c], self.models[c], self.resid[c] = out
            self.done += 1
            if self.progress is not None:
                self.progress(self.done, self.total, out[0])

    def selection(self, m, criterion, cv) -> Selection:
        rows = self.rows
        for r in rows.values():
            r["n_sites"] = m
        ok = sorted((r for r in rows.values() if r.get("error") is None), key=lambda r: r[criterion])
        if not ok:
            raise ValueError("no correlation model could be fitted: " +
                             "; ".join(f"{r['corr']}: {r['error']}" for r in rows.values()))
        for i, r in enumerate(ok, 1):
            r["rank"] = i
        table = ok + [r for r in rows.values() if r.get("error")]
        return Selection(table=table, models={c: mdl for c, mdl in self.models.items() if mdl is not None},
                         residuals={c: r for c, r in self.resid.items() if r is not None},
                         criterion=criterion, cv="loo" if cv == "loo" else f"{int(cv)}-fold")


def _finalists(rows, criterion) -> list[str]:
    """The :data:`FINALISTS` best screened models, plus a model nesting one of them."""
    ok = sorted((r for r in rows.values() if r.get("error") is None), key=lambda r: r[criterion])
    final = [r["corr"] for r in ok[:FINALISTS]]
    for big, small in _NESTING.items():
        if big in rows and big not in final and rows[big].get("error") is None \
                and any(s in final for s in small):
            final.append(big)
    return final


def _refit(c, run: _Run, final, X, Y, cv, seed, kriging_params):
    """Finalist ``c`` fitted on all sites from its screen optimum (and, for a nesting model,
    from the nested finalists' optima too)."""
    st = run.models[c]
    if st.theta_per_output:
        return _fit_row(c, X, Y, cv, seed, "final", kriging_params)
    start = [(st.theta_, float(st.nugget_[0]))]
    for small in _NESTING.get(c, ()):
        sm = run.models.get(small)
        if small in final and sm is not None and run.rows[small]["stage"] == "final":
            start.append((np.append(sm.theta_, _POWER[small]), float(sm.nugget_[0])))
    # the nugget is re-screened on the sites of the final search (all of them, or the subset
    # method's) unless the screen judged it at about this density already (the rule of the
    # coarse levels)
    searched = search_sites(kriging_params.get("method", "auto"), X.shape[0], kriging_params.get("subset_size"))
    again = searched >= RESCREEN_RATIO * st.nugget_sites_
    return _fit_row(c, X, Y, cv, seed, "final", dict(kriging_params, start=start, rescreen_start=again))
