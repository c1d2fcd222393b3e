"""The local predictor against the exact one: where to compare, the gate, the neighbourhood.

``predictor='auto'`` replaces the exact predictor of a large model by the local one
(:class:`kriging.local.LocalPredictor`) only where the check below says they agree, and it
picks the smallest neighbourhood that does.

What is compared
----------------
The difference ``d(x) = y_local(x) - y_exact(x)`` is judged against the exact model's own
uncertainty about a new measurement at ``x``: ``s(x)^2 = mse(x) + noise_variance`` (eq. 10
plus the nugget's noise).  If the exact model is calibrated, ``E (y_exact - y)^2 = s^2``, and
as ``d`` is a deterministic function of the data, ``E (y_local - y)^2 = s^2 + d^2`` up to a
cross term that averages out.  So the check's ratio

    ``rho = sqrt(mean_x (d(x) / s(x))^2)``   (per output)

is the mean, over the check points, of the relative growth of the expected squared
prediction error at each point: ``rho^2`` (per point, the RMS error grows by ``sqrt(1 +
r^2) - 1`` where the ratio is ``r``).  The gate is ``rho <= LOCAL_TOLERANCE`` (0.25: the
approximation's deviation is a quarter of the exact model's own uncertainty, the 4:1 ratio
calibration practice asks of a measuring instrument; squared errors grow by 6.25 % on
average per point, ~3 % in RMS).  It is an average of per-point ratios: where the
differences sit where ``s`` is large, the RMS error over all points can grow by more (up to
``rho * max s / rms s`` in the extreme); on the data sets measured it grew by less (Series A
held-out mean +1.3 % at ``rho`` = 0.23).

Normalising by ``s(x)`` rather than by the noise alone matters: where the data are sparse the
exact model is itself several noise SDs uncertain, and the local one differs from it most
there (on a 9,529-site model, the 1 % of held-out points with the largest differences carried
a third of their mean square, and had 7x the median exact MSE).  Judged by the noise alone,
those few points decide the verdict; judged by ``s(x)`` they count as what they are, points
where neither predictor is sure.

Where it is compared
--------------------
At ``n_points`` points near the data, half of each kind (seeded):

* midpoints between a random site and one of its 4 nearest neighbours (scaled metric),
  between sites;
* one neighbour step beyond a random site, away from its nearest neighbour (off the
  segment, about one neighbour spacing from the nearest site; halved where that lands on a
  site, as on a grid).  Neighbours closer than a tenth of the median spacing (repeated
  poses) are passed over.

New points of the same campaign (held-out rows) lie up to about one neighbour spacing from
the nearest site; at the sites themselves both predictors agree (they interpolate the same
values).  Against the ratio on new points, the check's largest ratio was +21 % on UR10
Series A's held-out rows (9,529 sites, 256 neighbours: these rows repeat measured poses, so
they are nearer the sites than a program's targets), +15 % on Series C's (2,218 random
poses, 384 neighbours) and -3 to -24 % on new uniform points of a synthetic 3-D field
(``tests/kriging/test_kriging_scaling.py``).

The neighbourhood size
----------------------
Unless ``n_neighbors`` is set, the check tries :data:`NEIGHBOR_SIZES` in turn and keeps the
first that passes (cost grows ~linearly with the size, the difference falls ~``L^-0.5`` to
``L^-0.75``); it
gives up, keeping the exact predictor, when a size fails by more than an ``L^-1.5`` decay
could make up before the largest.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .errors import SingularMatrixError
from .local import metric_scale
from .scaling import LOCAL_TOLERANCE

__all__ = ["check_points", "local_check", "requested", "still_valid", "NEIGHBOR_SIZES", "N_CHECK"]

#: Neighbourhood sizes tried by the check (``n_neighbors=None``), smallest first.
NEIGHBOR_SIZES = (256, 384, 512, 768, 1024)
#: Check points (the exact MSE costs ~m^2 each: ~6 s for 500 at m = 9,529).
N_CHECK = 400
#: Neighbours among which a midpoint's second site is drawn.
_MID_NEIGHBORS = 4
#: Extra neighbours looked at, so that repeated poses can be passed over.
_SKIP = 4
#: Step beyond a site, in units of the distance to its nearest neighbour.
_BEYOND = 1.0
#: The check gives up when a size fails by more than a decay ~L^-_GIVE_UP could make up
#: before the largest size (measured decays: ~L^-0.75 at 256-1024 neighbours, steeper below).
_GIVE_UP = 1.5


def check_points(S: np.ndarray, scale: np.ndarray, n_points: int, seed: int = 0) -> np.ndarray:
    """``n_points`` check points near the sites ``S`` (m, n) in the metric ``S * scale``
    (seeded): half midpoints between a random site and one of its 4 nearest neighbours, half
    points one neighbour step beyond a random site, away from its nearest neighbour.

    Neighbours closer than a tenth of the median neighbour spacing (repeated or near-repeated
    poses) are passed over, so that no step is ~0; a step beyond that lands within a quarter
    step of a site (a grid, where the mirrored neighbour is a site) is halved."""
    m = S.shape[0]
    Z = S * scale
    tree = cKDTree(Z)
    rng = np.random.default_rng(seed)
    i = rng.choice(m, min(n_points, m), replace=False)
    k = min(_MID_NEIGHBORS + _SKIP, m - 1)
    dist, nb = tree.query(Z[i], k + 1)
    dist, nb = dist.reshape(len(i), k + 1)[:, 1:], nb.reshape(len(i), k + 1)[:, 1:]
    spacing = float(np.median(dist[:, 0]))
    if not spacing > 0.0:
        spacing = float(np.median(dist[dist > 0])) if np.any(dist > 0) else 1.0
    # per point, its neighbours at a real distance, in order (rows without enough: the farthest)
    far = dist > 0.1 * spacing
    order = np.argsort(~far, axis=1, kind="stable")
    nb = np.take_along_axis(nb, order, axis=1)
    n_far = np.maximum(far.sum(axis=1), 1)
    half = len(i) // 2
    pick = (rng.random(half) * np.minimum(n_far[:half], _MID_NEIGHBORS)).astype(np.int64)
    mid = 0.5 * (S[i[:half]] + S[nb[np.arange(half), pick]])
    step = S[i[half:]] - S[nb[half:, 0]]
    beyond = S[i[half:]] + _BEYOND * step
    d_site, _ = tree.query(beyond * scale)
    on_site = d_site < 0.25 * _BEYOND * np.linalg.norm(step * scale, axis=1)
    beyond[on_site] -= 0.5 * _BEYOND * step[on_site]
    return np.vstack([mid, beyond])


def _ratio(y_local, y_exact, sd) -> np.ndarray:
    """Per output, ``sqrt(mean((y_local - y_exact) / sd)^2)``."""
    return np.sqrt(np.mean(((y_local - y_exact) / sd) ** 2, axis=0))


def requested(model) -> str:
    """What a check answers for: the neighbourhood size the user set, ``'local'`` (the
    local predictor asked for by name, default size) or ``'search'`` (``'auto'``)."""
    if model.n_neighbors:
        return str(int(model.n_neighbors))
    return "local" if model.predictor == "local" else "search"


def still_valid(check, model, n_points: int) -> bool:
    """Whether a stored check answers for ``model`` as it is set now: same gate, same
    request, same number of points (a check of an older version is not)."""
    return (isinstance(check, dict) and "tried" in check and check.get("tolerance") == LOCAL_TOLERANCE
            and check.get("requested") == requested(model)
            and check.get("n_points") == min(n_points, model.S_.shape[0]))


def local_check(model, n_points: int = N_CHECK) -> dict:
    """Check the local predictor of ``model`` (a fitted :class:`kriging.Kriging` with a global
    solve) against its exact one, choosing the neighbourhood size (module docstring).

    Leaves ``model.local_`` built at the size chosen, or None when no size agrees under
    ``'auto'``; factors the exact MSE needed are dropped again if the model had none.
    Returns a dict (output units): ``ratio`` per output at the size chosen (or the last
    tried), ``rms`` and ``max`` of the difference, ``noise_sd``, ``sd_rms`` (RMS of the exact
    predictive SD ``s(x)``), ``tried`` (list of ``[n_neighbors, max ratio]``),
    ``n_neighbors`` (the size chosen; None unless ``agrees``), ``requested``, ``n_points``,
    ``tolerance``, ``agrees`` and ``error`` (why no local model could be built, or None).
    Non-finite numbers are stored as None (``ratio`` then fails the gate).
    """
    m, n = model.S_.shape
    Sx = check_points(model.S_, metric_scale(model.corr, model.states_[0].theta, n), n_points)
    X = Sx * model.X_std_ + model.X_mean_
    saved, saved_local = model.predictor, getattr(model, "local_", None)
    asked = model.predictor == "local"          # checked as it is, whatever the verdict
    fixed = model.n_neighbors or (model._local_size() if asked else None)
    sizes = [fixed] if fixed else [L for L in NEIGHBOR_SIZES if L < m] or [m]
    no_factor = [st.C is None for st in model.states_]
    tried, error, rho, y_local = [], None, None, None
    try:
        model.predictor = "exact"
        y_exact, mse = model.predict(X, return_mse=True)
        for st, drop in zip(model.states_, no_factor):
            if drop:                # 0.7 GB a group at m = 9,529: not kept for the check's sake
                st.C = st.Ft = st.G = None
        y_exact, mse = np.atleast_2d(y_exact.T).T, np.atleast_2d(mse.T).T
        # a model sure of a point (no nugget, at a site) makes any difference count fully
        sd = np.maximum(np.sqrt(mse + model.noise_variance_), 1e-8 * np.sqrt(model.sigma2_))
        for L in sizes:
            built = getattr(model, "local_", None)
            if built is None or built[0].neighbors.shape[1] != min(L, m):
                try:
                    model._build_local(L)
                except SingularMatrixError as e:
                    if asked:
                        raise
                    error = str(e)       # no local model at this size: 'auto' stays exact
                    break
            y_local = np.empty((len(X), model.n_outputs_))
            model._predict_local(X, y_local, None, rebuild=False)      # the size being tried
            y_local = np.atleast_2d(model._output(y_local, None, False).T).T
            rho = _ratio(y_local, y_exact, sd)
            worst = float(rho.max()) if np.all(np.isfinite(rho)) else np.inf
            tried.append([int(L), worst if np.isfinite(worst) else None])
            if worst <= LOCAL_TOLERANCE or worst > LOCAL_TOLERANCE * (sizes[-1] / L) ** _GIVE_UP:
                break
    except BaseException:
        model.local_ = saved_local
        raise
    finally:
        model.predictor = saved
    agrees = bool(rho is not None and np.all(rho <= LOCAL_TOLERANCE))
    if not agrees and not asked:
        model.local_ = None       # 'auto' predicts exactly: the local arrays are not kept
    finite = (lambda v: [float(x) if np.isfinite(x) else None for x in v])
    d = None if y_local is None else y_local - y_exact
    return {"ratio": None if rho is None else finite(rho),
            "rms": None if d is None else finite(np.sqrt(np.mean(d * d, axis=0))),
            "max": None if d is None else finite(np.abs(d).max(axis=0)),
            "noise_sd": finite(np.sqrt(model.noise_variance_)),
            "sd_rms": finite(np.sqrt(np.mean(sd * sd, axis=0))), "tried": tried,
            "n_neighbors": int(tried[-1][0]) if agrees else None, "requested": requested(model),
            "n_points": int(len(Sx)), "tolerance": LOCAL_TOLERANCE, "agrees": agrees, "error": error}
