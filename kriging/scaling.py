"""How a fit scales with the number of sites m: which method, on which sites.

=========  ====================================================  =============  ==========
method     what it does                                          time           memory
=========  ====================================================  =============  ==========
exact      maximum likelihood on all sites (DACE's estimator)    ~20 m^3 evals  m^2 n pairs
subset     ML on ``subset_size`` sites, one exact solve on all   s^3 evals + m^3  m^2
local      ML on a subset, local kriging in neighbourhoods       s^3 evals + m L^2  m L
=========  ====================================================  =============  ==========

``method='auto'`` picks ``exact`` up to :data:`EXACT_MAX` sites, ``subset`` while the m x m
factor and one more matrix of that size fit in :data:`DENSE_MEMORY` bytes, ``local`` beyond.
Prediction (``predictor='auto'``) is exact, except for a 'local' fit, and beyond
:data:`PREDICT_EXACT_MAX` sites where the local predictor (:class:`kriging.local.LocalPredictor`)
agrees with the exact one within :data:`LOCAL_TOLERANCE` of the exact one's predictive SD on
check points (:mod:`kriging.localcheck`).  The measurements behind these numbers are in
``kriging/README.md`` ("how cost grows").
"""

from __future__ import annotations

import numpy as np

__all__ = ["METHODS", "PREDICTORS", "EXACT_MAX", "SUBSET_SIZE", "DENSE_MEMORY", "PREDICT_EXACT_MAX",
           "resolve_method", "resolve_predictor", "ml_subset", "search_sites", "dense_max", "RESCREEN_SIZE",
           "LOCAL_TOLERANCE"]

METHODS = ("auto", "exact", "subset", "local")
PREDICTORS = ("auto", "exact", "local")
#: Largest m for which 'auto' maximises the likelihood on all sites.
EXACT_MAX = 2500
#: Sites the likelihood is maximised on beyond EXACT_MAX (seeded random subset).
SUBSET_SIZE = 2000
#: Sites on which the 'subset' method re-screens the nugget its subset search found (exact
#: likelihood, a few factorisations; see :func:`kriging.optimize.rescreen`), when they are at
#: least :data:`kriging.optimize.RESCREEN_RATIO` times the subset.
RESCREEN_SIZE = 3000
#: Bytes the dense m x m matrices of one exact solve may take (the factor, plus one more
#: matrix of that size for the closed-form cross-validation).
DENSE_MEMORY = 2.0 * 2 ** 30
#: Largest m predicted with the exact predictor by 'auto' without asking whether the local
#: one agrees with it (see :meth:`kriging.Kriging.local_check`).
PREDICT_EXACT_MAX = 4000
#: The local predictor replaces the exact one ('auto') only where, on check points near the
#: sites, their RMS difference is at most this fraction of the exact model's predictive SD of
#: a new measurement (squared prediction errors then grow by 6.25 % on average per point,
#: ~3 % in RMS; see :mod:`kriging.localcheck`).
LOCAL_TOLERANCE = 0.25


def dense_max(memory: float = DENSE_MEMORY) -> int:
    """Largest m whose two m x m float64 matrices fit in ``memory`` bytes."""
    return int(np.sqrt(memory / 16.0))


def resolve_method(method: str, m: int) -> str:
    """The method used for ``m`` sites ('auto' resolved)."""
    if method != "auto":
        return method
    if m <= EXACT_MAX:
        return "exact"
    return "subset" if m <= dense_max() else "local"


def resolve_predictor(predictor: str, method: str, m: int, local_agrees=None) -> str:
    """The predictor used for a model fitted with ``method`` on ``m`` sites.

    ``'auto'``: the local predictor for a 'local' fit (it has no other); beyond
    :data:`PREDICT_EXACT_MAX` sites the local one when ``local_agrees()`` (a callable, the
    check against the exact predictor) says so; else the exact one.
    """
    if method == "local":
        if predictor == "exact":
            raise ValueError("this model was fitted with method='local': it has no global solve, "
                             "so it predicts with the local predictor only")
        return "local"
    if predictor != "auto":
        return predictor
    if m <= PREDICT_EXACT_MAX or local_agrees is None:
        return "exact"
    return "local" if local_agrees() else "exact"


def search_sites(method: str, m: int, subset_size: int | None = None) -> int:
    """Number of sites the likelihood search of a fit on ``m`` sites uses: all of them for
    'exact', ``subset_size`` (default :data:`SUBSET_SIZE`) of them for 'subset' and 'local'
    ('auto' resolved by :func:`resolve_method`)."""
    if resolve_method(method, m) == "exact":
        return m
    return min(m, subset_size or SUBSET_SIZE)


def ml_subset(m: int, size: int, seed: int = 0) -> np.ndarray:
    """Sorted indices of the (seeded, uniformly random) sites the likelihood search uses.

    Random rather than space-filling: a random subset keeps the proportion of close pairs,
    which is what tells the nugget from short-range correlation.
    """
    if size >= m:
        return np.arange(m)
    return np.sort(np.random.default_rng(seed).choice(m, size, replace=False))
