"""The seven DACE correlation models (paper eqs. 19-26; DACE ``corrgauss`` ... ``corrspline``).

Every model is a function of the componentwise differences ``d`` between two (normalised)
input points and of the parameter vector ``theta``:

========== ====================================================== =====================
name       R(theta, d)                                            theta entries
========== ====================================================== =====================
gauss      exp(-sum_k theta_k d_k^2)                              n
exp        exp(-sum_k theta_k |d_k|)                              n
expg       exp(-sum_k theta_k |d_k|^p),  p = theta[n] in (0, 2]   n + 1
lin        prod_k max(0, 1 - theta_k |d_k|)                       n
spherical  prod_k (1 - 1.5 xi_k + 0.5 xi_k^3), xi_k=min(1,theta_k|d_k|)   n
cubic      prod_k (1 - 3 xi_k^2 + 2 xi_k^3),  xi_k=min(1,theta_k|d_k|)    n
spline     prod_k g(xi_k), xi_k = theta_k |d_k|, g of eq. 26      n
========== ====================================================== =====================

with (eq. 26) ``g(xi) = 1 - 15 xi^2 + 30 xi^3`` for ``0 <= xi <= 0.2``,
``1.25 (1 - xi)^3`` for ``0.2 < xi < 1`` and ``0`` for ``xi >= 1``.

These are exactly DACE's definitions (the paper's eq. 24 for ``cubic`` agrees with DACE's
``corrcubic``: ``1 - xi^2 (3 - 2 xi)``).  A scalar ``theta`` (or, for ``expg``, a pair
``[theta, p]``) means the same value in every dimension, as in DACE.

The derivatives returned by :func:`correlation` are with respect to ``theta`` (what the
likelihood gradient needs), not with respect to ``d`` as DACE's second output.  For the
compactly supported models the derivative exists everywhere except on the measure-zero
sets ``theta_k |d_k| in {0.2, 1}``, where the one-sided value is returned.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CORRELATIONS", "n_theta", "expand_theta", "correlation"]

#: Names of the correlation models, in the paper's order.
CORRELATIONS: tuple[str, ...] = ("gauss", "exp", "expg", "lin", "spherical", "cubic", "spline")


def _check_name(name: str) -> str:
    if name not in CORRELATIONS:
        raise ValueError(f"unknown correlation model {name!r}; expected one of {', '.join(CORRELATIONS)}")
    return name


def n_theta(name: str, n: int) -> int:
    """Number of entries of ``theta`` for model ``name`` in ``n`` input dimensions."""
    return n + 1 if _check_name(name) == "expg" else n


def expand_theta(name: str, theta, n: int) -> np.ndarray:
    """Return ``theta`` as a full float vector of length :func:`n_theta` (name, n).

    Accepts the full vector, or (as DACE) a single value for all dimensions; for ``expg``
    a pair ``[theta, p]`` is also accepted.  Raises ``ValueError`` for anything else, for
    non-positive ``theta`` or an ``expg`` exponent outside (0, 2].
    """
    _check_name(name)
    t = np.atleast_1d(np.asarray(theta, dtype=float)).ravel()
    full = n_theta(name, n)
    if name == "expg":
        if t.size == 2 and n != 1:
            t = np.concatenate([np.full(n, t[0]), t[1:]])
        elif t.size != full:
            raise ValueError(f"expg needs theta of length 2 or {full} (n + 1), got {t.size}")
        if not (0.0 < t[-1] <= 2.0):
            raise ValueError(f"expg exponent theta[{n}] must be in (0, 2], got {t[-1]!r}")
    else:
        if t.size == 1:
            t = np.full(n, t[0])
        elif t.size != full:
            raise ValueError(f"{name} needs theta of length 1 or {full}, got {t.size}")
    if not np.all(np.isfinite(t)) or np.any(t[:n] <= 0.0):
        raise ValueError(f"theta must be finite and > 0, got {t}")
    return t


# --------------------------------------------------------------------------------------
# One-dimensional factors of the product models: value g(xi) and derivative g'(xi).


def _lin(xi):
    return np.maximum(0.0, 1.0 - xi)


def _dlin(xi):
    return np.where(xi < 1.0, -1.0, 0.0)


def _spherical(xi):
    x = np.minimum(xi, 1.0)
    return 1.0 - x * (1.5 - 0.5 * x * x)


def _dspherical(xi):
    return np.where(xi < 1.0, -1.5 + 1.5 * xi * xi, 0.0)


def _cubic(xi):
    x = np.minimum(xi, 1.0)
    return 1.0 - x * x * (3.0 - 2.0 * x)


def _dcubic(xi):
    return np.where(xi < 1.0, -6.0 * xi + 6.0 * xi * xi, 0.0)


def _spline(xi):
    x = np.minimum(xi, 1.0)
    u = 1.0 - x
    hi = u * u
    hi *= u
    hi *= 1.25
    lo = x <= 0.2
    if lo.any():
        xl = x[lo]
        hi[lo] = 1.0 - xl * xl * (15.0 - 30.0 * xl)
    return hi


def _dspline(xi):
    x = np.minimum(xi, 1.0)
    u = 1.0 - x
    hi = u * u
    hi *= -3.75
    lo = x <= 0.2
    if lo.any():
        xl = x[lo]
        hi[lo] = -30.0 * xl + 90.0 * xl * xl
    return hi


_FACTORS = {
    "lin": (_lin, _dlin),
    "spherical": (_spherical, _dspherical),
    "cubic": (_cubic, _dcubic),
    "spline": (_spline, _dspline),
}


def _product_model(name, theta, absd, want_jac, absdT=None):
    """Product models; ``absdT`` (n, k) is ``absd.T`` made contiguous (faster per dimension)."""
    g, dg = _FACTORS[name]
    if absdT is None:
        absdT = np.ascontiguousarray(absd.T)
    n = absdT.shape[0]
    xi = [absdT[j] * theta[j] for j in range(n)]
    gv = [g(x) for x in xi]
    r = gv[0].copy()
    for j in range(1, n):
        r *= gv[j]
    if not want_jac:
        return r, None
    # d r / d theta_j = g'(xi_j) |d_j| prod_{i != j} g(xi_i) = r g'(xi_j) |d_j| / g(xi_j).
    # Where g(xi_j) = 0 (xi_j >= 1) every model has g'(xi_j) = 0 and r = 0, so the
    # derivative is 0: the division is only done where g > 0.
    jac = np.empty((absdT.shape[1], n))
    for j in range(n):
        q = np.divide(r, gv[j], out=np.zeros_like(r), where=gv[j] > 0.0)
        q *= dg(xi[j])
        q *= absdT[j]
        jac[:, j] = q
    return r, jac


def _eval(name, theta, absd, want_jac, sqd=None, logd=None, absdT=None):
    """Correlation (and Jacobian w.r.t. theta) for nonnegative differences ``absd`` (k, n).

    ``sqd`` (absd**2) and ``logd`` (log absd) may be supplied precomputed (likelihood loop).
    """
    n = absd.shape[1]
    if name == "gauss":
        if sqd is None:
            sqd = absd * absd
        r = np.exp(-(sqd @ theta))
        jac = -sqd * r[:, None] if want_jac else None
        return r, jac
    if name == "exp":
        r = np.exp(-(absd @ theta))
        jac = -absd * r[:, None] if want_jac else None
        return r, jac
    if name == "expg":
        p = theta[n]
        if logd is None:
            with np.errstate(divide="ignore"):
                logd = np.log(absd)
        t = np.exp(p * logd)  # |d|^p, exactly 0 where d == 0
        r = np.exp(-(t @ theta[:n]))
        if not want_jac:
            return r, None
        jac = np.empty((absd.shape[0], n + 1))
        jac[:, :n] = -t * r[:, None]
        tl = t * np.where(absd > 0.0, logd, 0.0)
        jac[:, n] = -(tl @ theta[:n]) * r
        return r, jac
    return _product_model(name, theta, absd, want_jac, absdT)


def _fresh(name, shape):
    return np.empty(shape)


def _value_and_contractor(name, theta, absd, sqd=None, logd=None, logd0=None, absdT=None,
                          work=_fresh):
    """Correlations ``r`` and a function ``w -> sum_p w_p dr_p/dtheta`` (no (k, n) Jacobian
    is formed for the exponential family).

    ``work(name, shape)`` gives the (k, n) and (k,) scratch arrays the contraction needs
    (default: new ones); a likelihood search passes arrays it reuses from one evaluation to
    the next, since fresh arrays of this size cost as much in page faults as in arithmetic.
    ``r`` itself is always a new array (a GLS state may keep it).
    """
    n = absd.shape[1]
    k = absd.shape[0]
    if name in ("gauss", "exp"):
        base = (absd * absd if sqd is None else sqd) if name == "gauss" else absd
        r = np.exp(-(base @ theta))

        def contract_exp(w):
            wr = np.multiply(w, r, out=work("wr", (k,)))
            return -(wr @ base)

        return r, contract_exp
    if name == "expg":
        if logd is None:
            with np.errstate(divide="ignore"):
                logd = np.log(absd)
        t = np.multiply(logd, theta[n], out=work("t", (k, n)))
        np.exp(t, out=t)                              # |d|^p, exactly 0 where d == 0
        r = np.exp(-(t @ theta[:n]))

        def contract(w):
            wr = np.multiply(w, r, out=work("wr", (k,)))
            g = np.empty(n + 1)
            g[:n] = -(wr @ t)
            l0 = np.where(absd > 0.0, logd, 0.0) if logd0 is None else logd0
            tl = np.multiply(t, l0, out=work("tl", (k, n)))
            g[n] = -(wr @ (tl @ theta[:n]))
            return g

        return r, contract
    g, dg = _FACTORS[name]
    if absdT is None:
        absdT = np.ascontiguousarray(absd.T)
    xi = [np.multiply(absdT[j], theta[j], out=work(f"xi{j}", (k,))) for j in range(n)]
    gv = [g(x) for x in xi]
    r = gv[0].copy()
    for j in range(1, n):
        r *= gv[j]

    def contract(w):
        wr = np.multiply(w, r, out=work("wr", (k,)))
        q = work("q", (k,))
        out = np.empty(n)
        for j in range(n):
            q.fill(0.0)
            np.divide(wr, gv[j], out=q, where=gv[j] > 0.0)
            q *= dg(xi[j])
            out[j] = q @ absdT[j]
        return out

    return r, contract


def correlation(name: str, theta, d, return_jac: bool = False):
    """Evaluate a DACE correlation model.

    Parameters
    ----------
    name : str
        One of :data:`CORRELATIONS`.
    theta : array_like
        Parameters (see :func:`expand_theta`).
    d : array_like, shape (k, n)
        Componentwise differences between pairs of points (sign irrelevant).
    return_jac : bool
        Also return the derivative of each value with respect to each ``theta`` entry.

    Returns
    -------
    r : ndarray, shape (k,)
    jac : ndarray, shape (k, n_theta), only if ``return_jac``
    """
    d = np.asarray(d, dtype=float)
    if d.ndim == 1:
        d = d[None, :]
    if d.ndim != 2:
        raise ValueError(f"d must be 2-D (pairs x dimensions), got shape {d.shape}")
    th = expand_theta(name, theta, d.shape[1])
    r, jac = _eval(name, th, np.abs(d), return_jac)
    return (r, jac) if return_jac else r
