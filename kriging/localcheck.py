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

bounds the mean relative growth of the squared prediction error by ``rho^2``, and of the RMS
error by ``sqrt(1 + rho^2) - 1``.  The gate is ``rho <= LOCAL_TOLERANCE`` (0.25: the
approximation's deviation is at most a quarter of the exact model's own uncertainty, the 4:1
ratio calibration practice asks of a measuring instrument; the RMS error grows by at most
3.1 %).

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
  segment, about one neighbour spacing from the nearest site).

New points of the same campaign (held-out rows) lie up to about one neighbour spacing from
the nearest site; at the sites themselves both predictors agree (they interpolate the same
values).  The check's largest ratio was within 10 % of the one on new points, either side:
+5 % on UR10 Series A's held-out rows (9,529 sites, 256 neighbours), +8 % on Series C's
(2,218 sites, 384), -5 to -10 % on new uniform points of a synthetic 3-D field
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
from .local import N_NEIGHBORS, metric_scale
from .scaling import LOCAL_TOLERANCE

__all__ = ["check_points", "local_check", "NEIGHBOR_SIZES", "N_CHECK"]

#: Neighbourhood sizes tried by the check (``n_neighbors=None``), smallest first.
NEIGHBOR_SIZES = (256, 384, 512, 768, 1024)
#: Check points (the exact MSE costs ~m^2 each: ~6 s for 500 at m = 9,529).
N_CHECK = 400
#: Neighbours among which a midpoint's second site is drawn.
_MID_NEIGHBORS = 4
#: Step beyond a site, in units of the distance to its nearest neighbour.
_BEYOND = 1.0
#: The check gives up when a size fails by more than a decay ~L^-_GIVE_UP could make up
#: before the largest size (measured decays: ~L^-0.75 at 256-1024 neighbours, steeper below).
_GIVE_UP = 1.5


def check_points(S: np.ndarray, scale: np.ndarray, n_points: int, seed: int = 0) -> np.ndarray:
    """``n_points`` check points near the sites ``S`` (m, n) in the metric ``S * scale``:
    half midpoints between a random site and one of its 4 nearest neighbours, half points
    one neighbour step beyond a random site, away from its nearest neighbour (seeded)."""
    m = S.shape[0]
    rng = np.random.default_rng(seed)
    i = rng.choice(m, min(n_points, m), replace=False)
    k = min(_MID_NEIGHBORS, m - 1)
    _, nb = cKDTree(S * scale).query(S[i] * scale, k + 1)
    nb = nb.reshape(len(i), k + 1)
    half = len(i) // 2
    j = nb[np.arange(half), rng.integers(1, k + 1, half)]
    mid = 0.5 * (S[i[:half]] + S[j])
    beyond = S[i[half:]] + _BEYOND * (S[i[half:]] - S[nb[half:, 1]])
    return np.vstack([mid, beyond])


def _ratio(y_local, y_exact, sd) -> np.ndarray:
    """Per output, ``sqrt(mean((y_local - y_exact) / sd)^2)``."""
    return np.sqrt(np.mean(((y_local - y_exact) / sd) ** 2, axis=0))


def local_check(model, n_points: int = N_CHECK) -> dict:
    """Check the local predictor of ``model`` (a fitted :class:`kriging.Kriging` with a global
    solve) against its exact one, choosing the neighbourhood size (module docstring).

    Leaves ``model.local_`` built at the size chosen, or None when no size agrees.  Returns
    a dict (output units): ``ratio`` per output at the size chosen (or the last tried),
    ``rms`` and ``max`` of the difference, ``noise_sd``, ``sd_rms`` (RMS of the exact
    predictive SD ``s(x)``), ``tried`` (list of ``[n_neighbors, max ratio]``),
    ``n_neighbors``, ``n_points``, ``tolerance`` and ``agrees``.
    """
    m, n = model.S_.shape
    Sx = check_points(model.S_, metric_scale(model.corr, model.states_[0].theta, n), n_points)
    X = Sx * model.X_std_ + model.X_mean_
    saved = model.predictor
    # a size the user chose (or the local predictor asked for by name) is checked as it is
    fixed = model.n_neighbors or (N_NEIGHBORS if saved == "local" else None)
    sizes = [fixed] if fixed else [L for L in NEIGHBOR_SIZES if L < m] or [m]
    try:
        model.predictor = "exact"
        y_exact, mse = model.predict(X, return_mse=True)
        y_exact, mse = np.atleast_2d(y_exact.T).T, np.atleast_2d(mse.T).T
        sd = np.sqrt(mse + model.noise_variance_)
        model.predictor = "local"
        tried = []
        for L in sizes:
            built = getattr(model, "local_", None)
            if built is None or built[0].neighbors.shape[1] != min(L, m):
                try:
                    model._build_local(L)
                except SingularMatrixError:
                    if fixed:
                        raise
                    break               # no local model at this size: 'auto' stays exact
            y_local = np.atleast_2d(model.predict(X).T).T
            rho = _ratio(y_local, y_exact, sd)
            tried.append([int(L), float(rho.max())])
            if np.all(rho <= LOCAL_TOLERANCE) or rho.max() > LOCAL_TOLERANCE * (sizes[-1] / L) ** _GIVE_UP:
                break
    finally:
        model.predictor = saved
    if not tried:
        model.local_ = None
        return {"ratio": None, "tried": [], "n_neighbors": None, "n_points": int(len(Sx)),
                "tolerance": LOCAL_TOLERANCE, "agrees": False,
                "error": "a neighbourhood's correlation matrix is singular"}
    agrees = bool(np.all(rho <= LOCAL_TOLERANCE))
    if not agrees and not fixed:
        model.local_ = None       # 'auto' predicts exactly: the local arrays are not kept
    d = y_local - y_exact
    return {"ratio": rho.tolist(), "rms": np.sqrt(np.mean(d * d, axis=0)).tolist(),
            "max": np.abs(d).max(axis=0).tolist(), "noise_sd": np.sqrt(model.noise_variance_).tolist(),
            "sd_rms": np.sqrt(np.mean(sd * sd, axis=0)).tolist(), "tried": tried,
            "n_neighbors": int(tried[-1][0]), "n_points": int(len(Sx)),
            "tolerance": LOCAL_TOLERANCE, "agrees": agrees}
