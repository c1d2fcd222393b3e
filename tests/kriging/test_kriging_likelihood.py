"""Likelihood: analytic gradient, DACE's objective, recovery of known parameters, search."""

import numpy as np
import pytest

from kriging import CORRELATIONS, Kriging
from kriging.likelihood import DEFAULT_NUGGET, Likelihood
from kriging.optimize import boxmin
from kriging.regression import regpoly1
from kriging_reference import dace_objective


def _norm(X, Y):
    return ((X - X.mean(0)) / X.std(0, ddof=1), (Y - Y.mean(0)) / Y.std(0, ddof=1))


def _theta(name):
    th = np.array([0.7, 1.3, 0.4])
    if name in ("lin", "spherical", "spline"):
        th = th * 0.4
    # DACE's cubic is not positive definite for every theta (R fails Cholesky at 0.4 x th)
    return np.append(th, 1.5) if name == "expg" else th


@pytest.mark.parametrize("name", CORRELATIONS)
@pytest.mark.parametrize("eta", [None, 3e-3])
def test_gradient_matches_finite_differences(name, eta):
    rng = np.random.default_rng(7)
    X = rng.uniform(-1, 1, (60, 3))
    Y = np.column_stack([np.sin(3 * X[:, 0]) + X[:, 1], X[:, 2] ** 2 - X[:, 0]]) + 0.01 * rng.normal(size=(60, 2))
    S, Yn = _norm(X, Y)
    lik = Likelihood(S, Yn, regpoly1(S), name)
    th = _theta(name)
    e = DEFAULT_NUGGET(60) if eta is None else eta
    f, gt, ge, _ = lik.value_and_grad(th, e)
    assert f == pytest.approx(lik.value(th, e), rel=1e-12)
    h = 1e-6
    fd = np.empty(th.size)
    for k in range(th.size):
        tp, tm = th.copy(), th.copy()
        tp[k] *= np.exp(h)
        tm[k] *= np.exp(-h)
        fd[k] = (lik.value(tp, e) - lik.value(tm, e)) / (2 * h)   # d psi / d log theta_k
    an = th * gt
    if name == "expg":  # the exponent is searched directly, not in log
        an[-1] = gt[-1] * th[-1]
    # central differences: O(h^2) truncation, rounding ~ eps |f| / h ~ 1e-9
    np.testing.assert_allclose(an, fd, rtol=1e-5, atol=1e-8)
    if eta is not None:
        fe = (lik.value(th, e * np.exp(h)) - lik.value(th, e * np.exp(-h))) / (2 * h)
        assert e * ge == pytest.approx(fe, rel=1e-5, abs=1e-8)


@pytest.mark.parametrize("name", ["gauss", "expg", "spline"])
def test_objective_is_log_of_dace_objective_for_one_output(name):
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, (40, 3))
    y = np.sin(2 * X[:, 0]) * X[:, 1] + X[:, 2]
    S, Yn = _norm(X, y[:, None])
    lik = Likelihood(S, Yn, regpoly1(S), name)
    th = _theta(name)
    assert lik.value(th, DEFAULT_NUGGET(40)) == pytest.approx(
        np.log(dace_objective(name, th, X, y, 1)), rel=1e-9)


def _gp_draws(theta, m, n, p, eta, seed):
    """p independent draws of a zero-mean GP with gauss correlation theta on normalised
    sites, plus white noise of relative variance eta; returns X, Y and the true R."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 1, (m, n))
    S = (X - X.mean(0)) / X.std(0, ddof=1)
    d2 = (S[:, None, :] - S[None, :, :]) ** 2
    R = np.exp(-(d2 @ theta))
    L = np.linalg.cholesky(R + 1e-10 * np.eye(m))
    Y = L @ rng.normal(size=(m, p)) + np.sqrt(eta) * rng.normal(size=(m, p))
    return X, Y, R, d2


def _fisher_sd(R, d2, theta, eta, p, with_eta=True):
    """Asymptotic sd of (log theta_k, [log eta]) from the profile Fisher information
    I_ab = p/2 [tr(W_a W_b) - tr(W_a) tr(W_b) / m],  W_a = K^-1 dK/dphi_a."""
    m = R.shape[0]
    K = R + eta * np.eye(m)
    Ki = np.linalg.inv(K)
    dK = [-theta[k] * d2[:, :, k] * R for k in range(len(theta))]
    if with_eta:
        dK.append(eta * np.eye(m))
    W = [Ki @ D for D in dK]
    I = np.array([[np.sum(Wa * Wb.T) - np.trace(Wa) * np.trace(Wb) / m for Wb in W] for Wa in W])
    return np.sqrt(np.diag(np.linalg.inv(p / 2 * I)))


def test_theta_recovered_from_gaussian_process_draws():
    theta = np.array([2.0, 6.0])
    # a tiny known nugget in the draws and the fit keeps the smooth GP's R numerically exact
    X, Y, R, d2 = _gp_draws(theta, m=150, n=2, p=4, eta=1e-6, seed=11)
    k = Kriging(corr="gauss", regr=0, nugget=1e-6).fit(X, Y)
    sd = _fisher_sd(R, d2, theta, 1e-6, p=4, with_eta=False)
    z = (np.log(k.theta_) - np.log(theta)) / sd
    assert np.all(np.abs(z) < 4.0), (k.theta_, sd, z)
    assert not k.at_bounds_


def test_estimated_nugget_recovers_noise_level():
    theta = np.array([1.0, 3.0])
    eta = 0.05  # noise variance relative to the process variance
    X, Y, R, d2 = _gp_draws(theta, m=200, n=2, p=3, eta=eta, seed=12)
    k = Kriging(corr="gauss", regr=0, nugget="estimate").fit(X, Y)
    sd = _fisher_sd(R, d2, theta, eta, p=3)
    z = (np.log(k.nugget_[0]) - np.log(eta)) / sd[-1]
    assert abs(z) < 4.0, (k.nugget_, sd[-1])
    # noise variance in output units: eta * sigma2, each output within the same spread
    true_noise = eta * Y.var(0, ddof=1) / (1 + eta)   # sigma2 ~ var / (1 + eta)
    assert np.all(np.abs(np.log(k.noise_variance_ / true_noise)) < 4 * sd[-1] + 0.3)
    # with noise, prediction at the sites does not interpolate and the MSE is positive
    y, mse = k.predict(X, return_mse=True)
    assert np.all(mse > 0)
    assert np.sqrt(np.mean((y - Y) ** 2)) > 0.5 * np.sqrt(eta) * np.sqrt(k.sigma2_.mean())


def test_search_beats_every_start_and_reports_evaluations():
    rng = np.random.default_rng(13)
    X = rng.uniform(-1, 1, (80, 3))
    Y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2]
    k = Kriging(corr="gauss", regr=1).fit(X, Y)
    res = k.optim_[0]
    assert k.n_evals_ == res.n_evals > 5
    assert all(k.objective_[0] <= s[1] + 1e-12 for s in res.starts)
    # the optimum is a stationary point: random perturbations do not improve it
    S, Yn = _norm(X, Y[:, None])
    lik = Likelihood(S, Yn, regpoly1(S), "gauss")
    f0 = lik.value(k.theta_, k.nugget_[0])
    for _ in range(10):
        t = np.clip(k.theta_ * np.exp(0.05 * rng.normal(size=3)), k.theta_lower_, 30.0)
        # tolerance: the search stops at a log-likelihood gain < 1e-3, psi = -2 logL / m
        assert lik.value(t, k.nugget_[0]) >= f0 - 2e-3 / 80


def test_boxmin_reference_finds_comparable_optimum():
    rng = np.random.default_rng(14)
    X = rng.uniform(-1, 1, (60, 2))
    y = np.sin(3 * X[:, 0]) + 0.5 * np.cos(2 * X[:, 1])
    a = Kriging(corr="gauss", regr=0).fit(X, y)
    b = Kriging(corr="gauss", regr=0, optimizer="boxmin").fit(X, y)
    # boxmin is a coarse pattern search (few sweeps): it stops short of the L-BFGS-B optimum
    assert b.objective_[0] >= a.objective_[0] - 1e-9
    assert b.n_evals_ > 5
    # boxmin itself on a quadratic bowl in log-space
    t, f, nv = boxmin(lambda t: float(np.sum(np.log(t / [2.0, 0.5]) ** 2)), [1.0, 1.0], [0.01, 0.01], [10, 10])
    assert f < 0.05 and nv > 3


def test_theta_stays_within_bounds_that_keep_R_conditioned():
    # nearly linear data: an unbounded search would run theta towards 0
    rng = np.random.default_rng(15)
    X = rng.uniform(-1, 1, (100, 3))
    y = X @ [1.0, 2.0, -1.0] + 0.1 * X[:, 0] ** 2
    k = Kriging(corr="gauss", regr=0).fit(X, y)
    # the default lower bound is raised until cond(R) <= 1e10 at the isotropic corner, which
    # bounds cond(R) for every theta above it (Schur product theorem)
    assert k.theta_lower_[0] > 1e-3
    assert np.all(k.theta_ >= k.theta_lower_ * (1 - 1e-9)) and np.all(k.theta_ <= 30.0)
    assert k.rcond_[0] > 1e-11   # LAPACK's estimate is within a small factor
    k2 = Kriging(corr="gauss", regr=0, theta_bounds=(0.1, 10)).fit(X, y)
    assert np.all(k2.theta_ >= 0.1 * (1 - 1e-9))
    assert any("theta" in b for b in k2.at_bounds_)


def test_theta_per_output_and_isotropic():
    rng = np.random.default_rng(16)
    X = rng.uniform(-1, 1, (60, 2))
    Y = np.column_stack([np.sin(4 * X[:, 0]), np.cos(X[:, 1])])
    k = Kriging(corr="exp", theta_per_output=True).fit(X, Y)
    assert k.theta_.shape == (2, 2)
    for j in range(2):
        kj = Kriging(corr="exp").fit(X, Y[:, j])
        np.testing.assert_allclose(k.predict(X[:5])[:, j], kj.predict(X[:5]), rtol=1e-5, atol=1e-6)
    iso = Kriging(corr="expg", theta=[1.0, 1.5]).fit(X, Y)
    assert iso.theta_.shape == (3,) and iso.theta_[0] == iso.theta_[1]


def test_coarse_to_fine_search_reaches_the_full_search_optimum():
    rng = np.random.default_rng(17)
    X = rng.uniform(-1, 1, (400, 3))
    y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2] + 0.01 * rng.normal(size=400)
    a = Kriging(corr="gauss", nugget="estimate").fit(X, y)          # subset of 200, then full
    b = Kriging(corr="gauss", nugget="estimate", coarse=False).fit(X, y)
    assert a.n_evals_coarse_ > 0 and b.n_evals_coarse_ == 0
    # both stop at a log-likelihood gain < ~1e-3 per iteration: psi within ~2 * 0.01 / m
    assert abs(a.objective_[0] - b.objective_[0]) < 2 * 0.01 / 400
    np.testing.assert_allclose(a.predict(X[:20]), b.predict(X[:20]), atol=1e-3 * y.std())


def test_shared_pairs_state_reuse_and_default_starts():
    rng = np.random.default_rng(19)
    X = rng.uniform(-1, 1, (70, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]), X[:, 1] * X[:, 2]]) + 0.01 * rng.normal(size=(70, 2))
    S, Yn = _norm(X, Y)
    a = Likelihood(S, Yn[:, :1], regpoly1(S), "gauss")
    b = Likelihood(S, Yn[:, 1:], regpoly1(S), "gauss", pairs=a)
    c = Likelihood(S, Yn[:, 1:], regpoly1(S), "gauss")
    th = np.array([0.5, 1.0, 2.0])
    assert b.absd is a.absd
    fb, gb, eb, st = b.value_and_grad(th, 1e-3)
    fc, gc, ec, _ = c.value_and_grad(th, 1e-3)
    assert fb == fc and np.array_equal(gb, gc) and eb == ec
    assert b.state(th, 1e-3) is st and b.state(th, 2e-3) is not st
    assert b.state(th, 2e-3).objective == c.factor(th, 2e-3).objective
    # default starts: 2 for a shared theta, 1 per output group (explicit values win)
    k1 = Kriging(corr="gauss", nugget="estimate").fit(X, Y)
    k2 = Kriging(corr="gauss", nugget="estimate", theta_per_output=True).fit(X, Y)
    k3 = Kriging(corr="gauss", nugget="estimate", theta_per_output=True, n_starts=2).fit(X, Y)
    assert len(k1.optim_[0].starts) == 2
    assert [len(r.starts) for r in k2.optim_] == [1, 1]
    assert [len(r.starts) for r in k3.optim_] == [2, 2]
    with pytest.raises(ValueError, match="n_starts"):
        Kriging(n_starts=0).fit(X, Y)
