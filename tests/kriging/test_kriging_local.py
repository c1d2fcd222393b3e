"""The local predictor's two fast paths: local models interpolating the exact predictor's
values at the sites (``denoised``), and float32 correlations (``single``)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from kriging import Kriging
from kriging.crosscorr import cross_correlation
from kriging.local import LocalPredictor, metric_scale

NOISE = 0.05


def _broad(m, seed):
    """Noisy data of a rough field on 3 inputs, and a fixed broad expg model of it (small
    theta, a small nugget): the regime where the exact predictor's weights reach far."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (m, 3))
    F = np.column_stack([np.sin(3 * X[:, 0]) * X[:, 1] + 0.4 * np.abs(X[:, 2]) ** 1.5,
                         np.cos(2 * X[:, 1] + X[:, 2])])
    Y = F + NOISE * rng.standard_normal(F.shape)
    k = Kriging(corr="expg", theta=[0.08, 0.05, 0.06, 1.6], optimize=False, nugget=1e-3,
                method="exact").fit(X, Y)
    return k


def _midpoints(k, count=300):
    """Midpoints between random sites and their nearest neighbour (normalised space)."""
    Z = k.S_ * metric_scale(k.corr, k.theta_, k.S_.shape[1])
    i = np.random.default_rng(1).choice(len(Z), count, replace=False)
    _, j = cKDTree(Z).query(Z[i], 2)
    return 0.5 * (k.S_[i] + k.S_[j[:, 1]])


def _local(k, L, gamma, tol=None):
    st = k.states_[0]
    return LocalPredictor.build(k.corr, st.theta, st.eta, k.S_, k.F_, k.Y_, st.beta,
                                metric_scale(k.corr, st.theta, k.S_.shape[1]), n_neighbors=L,
                                cell_size=16, gamma=gamma, tol=tol)


def test_interpolating_the_exact_predictor_halves_the_local_error():
    k = _broad(1500, seed=0)
    st = k.states_[0]
    Sx = _midpoints(k)
    trend = np.column_stack([np.ones(len(Sx)), Sx]) @ st.beta
    exact = trend + cross_correlation(k.corr, st.theta, Sx, k.S_) @ st.gamma
    rms = {}
    for name, gamma in (("smoothing", None), ("denoised", st.gamma)):
        lp = _local(k, 64, gamma)
        assert lp.denoised == (gamma is not None) and not lp.single
        rms[name] = np.sqrt(np.mean((trend + lp.correction(Sx, 1) - exact) ** 2))
    # measured ~0.4-0.5x; the local models are both far from exact (64 of 1,500 sites)
    assert rms["denoised"] < 0.7 * rms["smoothing"], rms
    assert rms["smoothing"] > 0.02 * NOISE / k.Y_std_.max()


@pytest.mark.parametrize("corr,theta", [("gauss", [0.6, 0.3, 0.5]), ("exp", [0.4, 0.2, 0.3]),
                                        ("expg", [0.08, 0.05, 0.06, 1.6])])
def test_float32_correlations_within_their_estimated_rounding(corr, theta):
    k = _broad(1200, seed=2).set_params(corr=corr, theta=theta)
    k.fit(k.X_mean_ + k.X_std_ * k.S_, k.Y_mean_ + k.Y_std_ * k.Y_)
    st = k.states_[0]
    lp64 = _local(k, 96, st.gamma)
    est = LocalPredictor.rounding32(lp64.alpha)
    lp32 = _local(k, 96, st.gamma, tol=est)          # allowed exactly the estimate: float32
    assert not lp64.single and lp32.single
    assert not _local(k, 96, st.gamma, tol=0.5 * est).single
    Sx = np.vstack([_midpoints(k), np.random.default_rng(3).uniform(-1.5, 1.5, (300, 3))])
    d = lp32.correction(Sx, 2) - lp64.correction(Sx, 1)
    rms = np.sqrt(np.mean(d * d, axis=0))
    # the estimate is ~2x the RMS rounding measured, and not a wild overestimate either
    assert np.all(rms <= est) and np.all(rms > 0.1 * est), (rms, est)


def test_product_correlations_stay_float64_and_denoised_models_refuse_local_loo():
    k = _broad(600, seed=4)
    st = k.states_[0]
    lp = _local(k, 64, st.gamma, tol=np.inf)
    assert lp.single
    with pytest.raises(ValueError, match="exact model"):
        lp.loo(k.Y_, k.F_, st.beta)
    c = Kriging(corr="spline", theta=[2.0, 2.0, 2.0], optimize=False, nugget=1e-2).fit(
        k.X_mean_ + k.X_std_ * k.S_, k.Y_mean_ + k.Y_std_ * k.Y_)
    s = c.states_[0]
    lc = LocalPredictor.build(c.corr, s.theta, s.eta, c.S_, c.F_, c.Y_, s.beta, np.ones(3),
                              n_neighbors=64, gamma=s.gamma, tol=np.inf)
    assert not lc.single
