"""Speed and accuracy of the kriging package against its peers, in one run.

Reference problem (issue 3): m = 500 training sites, n = 6 inputs like KR 500-3 joint
angles (radians, a measurement region inside the axis limits), p = 3 smooth error
components of ~1 mm with 0.01 mm Gaussian measurement noise; held-out RMSE against the
noise-free truth on 2000 further sites; prediction speed on 100,000 sites.

Rows:
  ours <corr> est     Kriging(corr, regr=1, nugget='estimate')  (the recommended setting)
  ours <corr> dace    Kriging(corr, regr=1) with DACE's nugget (interpolates the noise)
  ours gauss boxmin   the same likelihood searched with DACE's boxmin (reference)
  select (7 x LOO)    kriging.select over the seven models, nugget='estimate'
  sklearn GPR         GaussianProcessRegressor, C * RBF(anisotropic) + WhiteKernel, one fit
                      per output, normalize_y, inputs standardised as ours
  SMT KRG             smt.surrogate_models.KRG (squar_exp, per output) if importable; run in
                      a subprocess with a time limit (--smt-timeout)

Peers are benchmark-only dependencies (pip install scikit-learn smt).  Usage::

    python benchmarks/bench_kriging.py [--quick] [--no-smt] [--smt-timeout 300]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

import kriging
from kriging import CORRELATIONS, Kriging, select

DEG = np.pi / 180.0
# a measurement region inside the KR 500-3 axis limits (A1 +-185, A2 -130..20, A3 -100..144,
# A4 +-350, A5 +-120, A6 +-350 deg)
LO = np.array([-40.0, -100.0, 60.0, -40.0, -40.0, -60.0]) * DEG
HI = np.array([40.0, -50.0, 120.0, 40.0, 40.0, 60.0]) * DEG


def truth(A: np.ndarray) -> np.ndarray:
    """Smooth 3-D position error (mm) of joint angles, geometric-like, ~1 mm."""
    a1, a2, a3, a4, a5, a6 = A.T
    c23, s23 = np.cos(a2 + a3), np.sin(a2 + a3)
    ex = 0.6 * np.cos(a1) * np.sin(a2) + 0.4 * c23 * np.cos(a1) + 0.2 * np.sin(a5) * np.cos(a4) + 0.1 * np.sin(a1 + a6)
    ey = 0.5 * np.sin(a1) * np.cos(a2) - 0.3 * s23 * np.sin(a1) + 0.25 * np.sin(a4) * np.cos(a5) + 0.1 * np.cos(a6)
    ez = 0.7 * np.cos(a2) + 0.35 * s23 + 0.15 * np.cos(a5) * np.sin(a4 + a1) + 0.05 * np.sin(2 * a3)
    return np.column_stack([ex, ey, ez])


def make_data(m: int, seed: int, noise: float = 0.01):
    rng = np.random.default_rng(seed)
    A = LO + (HI - LO) * rng.random((m, 6))
    E = truth(A)
    return A, E, E + noise * rng.standard_normal(E.shape)


def rmse(P, T) -> float:
    return float(np.sqrt(np.mean((np.asarray(P) - T) ** 2)))


def predict_rate(model, Xp, repeat: int = 3) -> float:
    """Points per second, best of ``repeat`` calls (the first also starts the thread pool)."""
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        model.predict(Xp)
        best = min(best, time.perf_counter() - t)
    return Xp.shape[0] / best


def row(name, fit_s, evals, err, rate, noise=None, note=""):
    ev = "" if evals is None else f"{evals:d}"
    rt = "" if rate is None else f"{rate:,.0f}"
    ns = "" if noise is None else f"{noise:.4f}"
    print(f"{name:<22}{fit_s:>9.2f}{ev:>7}{err:>11.5f}{rt:>12}{ns:>9}  {note}", flush=True)


SMT_SCRIPT = r"""
import sys, time, json, numpy as np
from smt.surrogate_models import KRG
d = np.load(sys.argv[1])
X, Y, Xt = d["X"], d["Y"], d["Xt"]
out = []
for j in range(int(sys.argv[2])):
    t = time.perf_counter()
    sm = KRG(theta0=[1e-2] * X.shape[1], print_global=False)
    sm.set_training_values(X, Y[:, j]); sm.train()
    out.append((time.perf_counter() - t, sm.predict_values(Xt)[:, 0].tolist()))
    print(json.dumps(out[-1]), flush=True)
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="skip the DACE-nugget rows and SMT")
    ap.add_argument("--no-smt", action="store_true")
    ap.add_argument("--no-sklearn", action="store_true")
    ap.add_argument("--smt-timeout", type=float, default=300.0, help="seconds for SMT (all outputs)")
    ap.add_argument("--smt-outputs", type=int, default=1, help="outputs SMT fits (it is slow)")
    args = ap.parse_args(argv)

    X, E, Y = make_data(500, seed=0)
    Xt, Et, _ = make_data(2000, seed=1)
    Xp = LO + (HI - LO) * np.random.default_rng(2).random((100_000, 6))
    print(f"kriging {kriging.__version__}; numpy {np.__version__}; {os.cpu_count()} CPUs; "
          f"m=500 n=6 p=3, noise 0.01 mm; held-out RMSE vs noise-free truth on 2000 sites")
    print(f"{'model':<22}{'fit s':>9}{'evals':>7}{'RMSE mm':>11}{'predict/s':>12}{'noise':>9}")

    for c in CORRELATIONS:
        k = Kriging(corr=c, regr=1, nugget="estimate").fit(X, Y)
        row(f"ours {c} est", k.fit_time_, k.n_evals_, rmse(k.predict(Xt), Et), predict_rate(k, Xp),
            float(np.sqrt(k.noise_variance_.mean())),
            "bounds: " + ",".join(b.replace("log ", "") for b in k.at_bounds_) if k.at_bounds_ else "")
    # the compact-support models with a theta that puts most pairs beyond their first piece
    # (spline's second branch, clipping at 1): the ranges no longer let the kernel skip it
    for c in ("spherical", "spline"):
        k0 = Kriging(corr=c, regr=1, nugget="estimate").fit(X, Y)
        k = Kriging(corr=c, regr=1, theta=8 * k0.theta_, optimize=False).fit(X, Y)
        row(f"ours {c} theta x8", 0.0, 0, rmse(k.predict(Xt), Et), predict_rate(k, Xp), None,
            "prediction with every branch (not a fit)")
    # like for like with scikit-learn's per-output GPR (constant mean, own kernel per output)
    k = Kriging(corr="gauss", regr=0, nugget="estimate", theta_per_output=True).fit(X, Y)
    ours_po = rmse(k.predict(Xt), Et)
    row("ours gauss est/output", k.fit_time_, k.n_evals_, ours_po, predict_rate(k, Xp),
        float(np.sqrt(k.noise_variance_.mean())), "regr=0, theta_per_output (as sklearn)")
    ours_po_time = k.fit_time_
    if not args.quick:
        for c in CORRELATIONS:
            k = Kriging(corr=c, regr=1).fit(X, Y)
            row(f"ours {c} dace", k.fit_time_, k.n_evals_, rmse(k.predict(Xt), Et), None)
        k = Kriging(corr="gauss", regr=1, optimizer="boxmin").fit(X, Y)
        row("ours gauss boxmin", k.fit_time_, k.n_evals_, rmse(k.predict(Xt), Et), None, None,
            "DACE pattern search, DACE nugget")

    t = time.perf_counter()
    sel = select(X, Y, nugget="estimate")
    t_sel = time.perf_counter() - t
    row("select (7 x LOO)", t_sel, sum(r["n_evals"] for r in sel.table if r.get("error") is None),
        rmse(sel.best_model.predict(Xt), Et), None, None, f"best: {sel.best}")

    if not args.no_sklearn:
        try:
            from sklearn.gaussian_process import GaussianProcessRegressor
            from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
        except ImportError:
            print("sklearn GPR: not installed (pip install scikit-learn)")
        else:
            mu, sd = X.mean(0), X.std(0, ddof=1)
            Xs, Xts, Xps = (X - mu) / sd, (Xt - mu) / sd, (Xp[:20000] - mu) / sd
            P = np.empty_like(Et)
            t_all, noise = 0.0, []
            gps = []
            for j in range(3):
                kern = (ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(6), (1e-2, 1e3))
                        + WhiteKernel(1e-3, (1e-8, 1e0)))
                gp = GaussianProcessRegressor(kern, normalize_y=True, random_state=0)
                t = time.perf_counter()
                gp.fit(Xs, Y[:, j])
                t_all += time.perf_counter() - t
                P[:, j] = gp.predict(Xts)
                noise.append(gp.kernel_.k2.noise_level * gp._y_train_std ** 2)
                gps.append(gp)
            t = time.perf_counter()
            gps[0].predict(Xps)
            rate = Xps.shape[0] / (time.perf_counter() - t)
            row("sklearn GPR (3 fits)", t_all, None, rmse(P, Et), rate, float(np.sqrt(np.mean(noise))),
                f"{t_all / 3:.2f} s per output")
            print(f"{'':<22}-> ours gauss est/output is {t_all / ours_po_time:.0f}x faster, RMSE "
                  f"{ours_po:.5f} vs {rmse(P, Et):.5f}; per output sklearn "
                  + " ".join(f"{rmse(P[:, j], Et[:, j]):.5f}" for j in range(3)))

    if not (args.no_smt or args.quick):
        try:
            import smt  # noqa: F401
        except ImportError:
            print("SMT KRG: not installed (pip install smt), skipped")
        else:
            import json
            import tempfile
            mu, sd = X.mean(0), X.std(0, ddof=1)
            with tempfile.TemporaryDirectory() as d:
                f = os.path.join(d, "data.npz")
                np.savez(f, X=(X - mu) / sd, Y=Y, Xt=(Xt - mu) / sd)
                try:
                    out = subprocess.run([sys.executable, "-c", SMT_SCRIPT, f, str(args.smt_outputs)],
                                         capture_output=True, text=True, timeout=args.smt_timeout)
                    lines = out.stdout.strip().splitlines()
                except subprocess.TimeoutExpired as e:
                    lines = (e.stdout or b"").decode().strip().splitlines() if isinstance(e.stdout, bytes) \
                        else (e.stdout or "").strip().splitlines()
                    if not lines:
                        print(f"SMT KRG: no output fitted within {args.smt_timeout:.0f} s (1 output)")
                res = [json.loads(ln) for ln in lines if ln.startswith("[")]
                for j, (ts, pred) in enumerate(res):
                    row(f"SMT KRG output {j}", ts, None, rmse(np.array(pred), Et[:, j]), None, None,
                        "1 output (RMSE of that output)")

    print("\nselection table (closed-form LOO, nugget='estimate'):")
    print(sel)


if __name__ == "__main__":
    main()
