"""The scalable fit: exact solve without pair arrays, subset and local methods, the local
predictor against the exact one, warm starts and the nugget re-screen, file round trips."""

import numpy as np
import pytest

import kriging.io as kio
import kriging.local as klocal
import kriging.localcheck as kcheck
import kriging.model as kmodel
import kriging.scaling as kscaling
from kriging import Kriging, kfold_residuals, load, loo_residuals
from kriging.likelihood import Likelihood, gls_solve
from kriging.optimize import ParamSpace, revived
from kriging.regression import regpoly1

NOISE = 0.02


def _field(X):
    return np.column_stack([np.sin(2.0 * X[:, 0]) + 0.5 * X[:, 1] ** 2,
                            np.cos(1.5 * X[:, 2]) * X[:, 0] + 0.3 * X[:, 1]])


def _data(m, seed=0, n=3):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (m, n))
    F = _field(X)
    return X, F + NOISE * rng.standard_normal(F.shape), F


@pytest.mark.parametrize("corr,theta", [("gauss", [0.7, 0.4, 0.5]), ("expg", [0.5, 0.3, 0.4, 1.5]),
                                        ("spline", [0.2, 0.3, 0.25]), ("cubic", [0.3, 0.2, 0.2])])
def test_gls_solve_equals_the_pair_array_factorisation(corr, theta):
    X, Y, _ = _data(700)
    S = (X - X.mean(0)) / X.std(0, ddof=1)
    F = regpoly1(S)
    a = Likelihood(S, Y, F, corr).factor(np.array(theta), 1e-3)
    b = gls_solve(S, Y, F, corr, np.array(theta), 1e-3)
    assert abs(a.objective - b.objective) < 1e-10
    np.testing.assert_allclose(b.gamma, a.gamma, rtol=1e-9, atol=1e-9 * np.abs(a.gamma).max())
    assert b.rcond() == pytest.approx(a.rcond(), rel=1e-9)


def test_subset_method_is_the_exact_predictor_at_the_subset_optimum():
    X, Y, _ = _data(900)
    k = Kriging(corr="gauss", nugget="estimate", method="subset", subset_size=300).fit(X, Y)
    assert k.method_ == "subset" and len(k.ml_sites_) == 300 and k.predictor_ == "exact"
    ref = Kriging(corr="gauss", theta=k.theta_, nugget=float(k.nugget_[0]), optimize=False,
                  method="exact").fit(X, Y)
    Xp = _data(200, seed=1)[0]
    np.testing.assert_allclose(k.predict(Xp), ref.predict(Xp), rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(loo_residuals(k), loo_residuals(ref), rtol=1e-7, atol=1e-10)


def test_nugget_rescreen_recovers_the_noise_a_small_subset_misses():
    # 200 of 1,500 sites: the subset alone cannot separate the noise; re-screened on more
    # sites, the estimated noise variance is the true one within sampling error
    X, Y, _ = _data(1500, seed=2)
    k = Kriging(corr="gauss", nugget="estimate", method="subset", subset_size=200).fit(X, Y)
    sd = np.sqrt(k.noise_variance_)
    assert np.all(np.abs(sd / NOISE - 1.0) < 0.25), sd


def test_local_predictor_tracks_the_exact_one_and_is_continuous():
    X, Y, truth = _data(2000, seed=3)
    k = Kriging(corr="gauss", nugget="estimate", method="subset", subset_size=400,
                predictor="local").fit(X, Y)
    Xp = _data(1000, seed=4)[0] * 0.95
    yl, ml = k.predict(Xp, return_mse=True)
    k.predictor = "exact"
    ye, me = k.predict(Xp, return_mse=True)
    dev = np.abs(yl - ye)
    # the local model uses 256 of 2,000 sites: within a fraction of the noise of the exact
    assert np.sqrt(np.mean(dev ** 2)) < 0.25 * NOISE and dev.max() < 1.5 * NOISE
    # conditioning on fewer sites cannot lower the variance (up to the blending)
    assert np.mean(ml >= me * (1 - 1e-6)) > 0.99
    # against the noise-free truth the local model adds an error well below the noise (the
    # exact model averages the noise over all 2,000 sites, the local one over 256)
    err_l = np.sqrt(np.mean((yl - _field(Xp)) ** 2))
    err_e = np.sqrt(np.mean((ye - _field(Xp)) ** 2))
    assert np.sqrt(max(err_l ** 2 - err_e ** 2, 0.0)) < 0.25 * NOISE
    # continuous along a fine segment crossing many cells: no jump beyond the local slope
    k.predictor = "local"
    t = np.linspace(0, 1, 2001)[:, None]
    seg = -0.8 + 1.6 * t * np.array([[1.0, 0.7, -0.9]])
    ys = k.predict(seg)
    steps = np.abs(np.diff(ys, axis=0)).max(axis=0)
    slope = np.abs(np.diff(_field(seg), axis=0)).max(axis=0)
    assert np.all(steps < 3.0 * slope + 1e-6), (steps, slope)


def test_local_check_picks_the_smallest_neighbourhood_within_the_gate(tmp_path, monkeypatch):
    # a model "large" enough for 'auto' to ask the check, sizes small enough to fail first
    monkeypatch.setattr(kscaling, "PREDICT_EXACT_MAX", 500)
    monkeypatch.setattr(kcheck, "NEIGHBOR_SIZES", (8, 12, 16, 24, 32))
    X, Y, _ = _data(1500, seed=9)
    k = Kriging(corr="gauss", nugget="estimate", method="subset", subset_size=400).fit(X, Y)
    k.save(tmp_path / "m.npz")          # 'auto' resolved (the check run) as the model is saved
    assert k.predictor_ == "local"
    ch = k.local_check_
    tau, tried = ch["tolerance"], ch["tried"]
    sizes = [L for L, _ in tried]
    # the sizes in order until the first that passes; 8 neighbours do not (seeded data)
    assert len(sizes) >= 2 and sizes == list(kcheck.NEIGHBOR_SIZES[:len(sizes)])
    assert all(r > tau for _, r in tried[:-1]) and tried[-1][1] <= tau and ch["agrees"]
    assert k.local_[0].neighbors.shape[1] == sizes[-1] == ch["n_neighbors"]
    # the ratio is the RMS difference over the exact model's predictive SD at the check points
    P = kcheck.check_points(k.S_, klocal.metric_scale("gauss", k.states_[0].theta, 3), kcheck.N_CHECK)
    Xc = P * k.X_std_ + k.X_mean_
    yl = k.predict(Xc)
    k.predictor = "exact"
    ye, me = k.predict(Xc, return_mse=True)
    sd = np.sqrt(me + k.noise_variance_)
    np.testing.assert_allclose(np.sqrt(np.mean(((yl - ye) / sd) ** 2, axis=0)), ch["ratio"], rtol=1e-9)
    # ... and stands for new points from the same distribution (measured on this field and
    # two measured data sets: new / check 0.8-1.3; the band allows the sampling error of 400
    # check points)
    Xn = _data(2000, seed=10)[0]
    ye, me = k.predict(Xn, return_mse=True)
    k.predictor = "auto"
    ratio_new = np.sqrt(np.mean(((k.predict(Xn) - ye) ** 2 / (me + k.noise_variance_)), axis=0))
    assert np.all((0.7 * np.array(ch["ratio"]) < ratio_new) & (ratio_new < 1.5 * np.array(ch["ratio"])))
    # the chosen predictor and its check travel with the model file
    k2 = load(tmp_path / "m.npz")
    assert k2.local_check_ == k.local_check_
    monkeypatch.setattr(kmodel, "check_local", lambda *a: pytest.fail("checked again after loading"))
    assert k2.predictor_ == "local" and k2.local_[0].neighbors.shape[1] == sizes[-1]
    monkeypatch.undo()
    monkeypatch.setattr(kscaling, "PREDICT_EXACT_MAX", 500)
    monkeypatch.setattr(kcheck, "NEIGHBOR_SIZES", (8, 12, 16, 24, 32))
    np.testing.assert_array_equal(k2.predict(Xn[:50]), k.predict(Xn[:50]))
    # another size asked for: the stored check does not answer for it, and the predictor
    # is rebuilt at that size
    k.n_neighbors = 24
    assert k.local_check()["requested"] == "24" and k.local_check_["tried"][0][0] == 24
    k.predict(Xn[:5])
    assert k.local_[0].neighbors.shape[1] == 24
    k.n_neighbors = None
    k.local_check_ = k.local_ = None
    # a gate no size can meet: the check gives up early and 'auto' stays exact
    monkeypatch.setattr(kcheck, "LOCAL_TOLERANCE", 1e-3)
    k.local_check_ = k.local_ = None
    assert k.predictor_ == "exact" and k.local_ is None
    assert not k.local_check_["agrees"] and len(k.local_check_["tried"]) == 1
    assert k.local_check_["n_neighbors"] is None          # a failed check chooses no size


def test_local_method_fits_without_a_global_solve(monkeypatch):
    X, Y, truth = _data(1200, seed=5)
    k = Kriging(corr="exp", nugget="estimate", method="local", subset_size=300,
                n_neighbors=128).fit(X, Y)
    assert k.method_ == "local" and k.gamma_ is None and k.states_[0].C is None
    e = loo_residuals(k)
    assert e.shape == Y.shape and np.all(np.isfinite(e))
    # LOO residuals are those of prediction errors: about the noise plus the model error
    assert NOISE < np.sqrt(np.mean(e ** 2)) < 10 * NOISE
    Xp = _data(300, seed=6)[0] * 0.9
    assert np.sqrt(np.mean((k.predict(Xp) - _field(Xp)) ** 2)) < 3 * NOISE
    with pytest.raises(ValueError, match="local"):
        kfold_residuals(k, k=5)
    k.predictor = "exact"
    with pytest.raises(ValueError, match="local"):
        k.predict(Xp)


@pytest.mark.parametrize("method", ["subset", "local"])
def test_large_model_files_round_trip(tmp_path, monkeypatch, method):
    monkeypatch.setattr(kio, "FACTOR_STORE_MAX", 100)     # factors recomputed after loading
    X, Y, _ = _data(800, seed=7)
    k = Kriging(corr="gauss", nugget="estimate", method=method, subset_size=200,
                predictor="local", n_neighbors=96).fit(X, Y)
    k.save(tmp_path / "m.npz")
    k2 = load(tmp_path / "m.npz")
    assert k2.method_ == method and k2.states_[0].C is None and k2.local_ is not None
    Xp = _data(100, seed=8)[0]
    y1, s1 = k.predict(Xp, return_mse=True)
    y2, s2 = k2.predict(Xp, return_mse=True)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_allclose(s1, s2, rtol=1e-12)
    if method == "subset":
        # the factor recomputed after loading rounds like the original: ~cond x eps
        tol = 1e-14 / min(k.rcond_)
        np.testing.assert_allclose(loo_residuals(k2), loo_residuals(k), rtol=1e-6, atol=tol)
        k2.predictor = "exact"
        k.predictor = "exact"
        np.testing.assert_allclose(k2.predict(Xp, return_mse=True)[1], k.predict(Xp, return_mse=True)[1],
                                   rtol=1e-6, atol=tol * float(k.sigma2_.max()))


def test_warm_start_from_a_nearby_optimum(tmp_path):
    X, Y, _ = _data(600, seed=9)
    ref = Kriging(corr="gauss", nugget="estimate").fit(X, Y)
    k = Kriging(corr="gauss", nugget="estimate", start=(ref.theta_ * 1.3, float(ref.nugget_[0]) * 2)).fit(X, Y)
    assert k.objective_[0] == pytest.approx(ref.objective_[0], abs=2e-3)
    assert k.n_evals_coarse_ == 0
    # several starts: the best is refined; the parameter survives a model file
    far = (ref.theta_ * 30.0, 0.5)
    k2 = Kriging(corr="gauss", nugget="estimate", start=[far, (ref.theta_, float(ref.nugget_[0]))]).fit(X, Y)
    assert k2.objective_[0] == pytest.approx(ref.objective_[0], abs=2e-3)
    k2.save(tmp_path / "w.npz")
    k3 = load(tmp_path / "w.npz")
    np.testing.assert_array_equal(k3.predict(X[:5]), k2.predict(X[:5]))
    assert np.allclose(k3.start[1][0], ref.theta_)


def test_revived_brings_switched_off_inputs_back():
    space = ParamSpace(n=4, expg=False, isotropic=False, estimate_eta=True, eta_fixed=0.0,
                       theta_lo=np.full(4, 1e-6), theta_hi=np.full(4, 30.0), p_bounds=(0.2, 2.0),
                       eta_bounds=(1e-8, 1.0))
    x = space.pack(np.array([0.3, 1e-6, 0.1, 2e-5]), 1e-3)
    (y,) = revived(space, x)
    th, eta = space.unpack(y)
    np.testing.assert_allclose(th, [0.3, np.sqrt(0.03), 0.1, np.sqrt(0.03)])
    assert eta == pytest.approx(1e-3)
    assert revived(space, space.pack(np.array([0.3, 0.2, 0.1, 0.4]), 1e-3)) == []


def test_farthest_points_cover_evenly():
    Z = np.random.default_rng(0).uniform(0, 1, (2000, 2))
    c = klocal.farthest_points(Z, 50)
    assert len(np.unique(c)) == 50
    d = np.sqrt(((Z[:, None, :] - Z[c][None]) ** 2).sum(-1)).min(1)
    # an even cover of the unit square by 50 points: every point within ~1.5 / sqrt(50)
    assert d.max() < 1.5 / np.sqrt(50)
